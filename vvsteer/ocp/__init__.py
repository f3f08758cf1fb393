"""vvsteer.ocp"""
