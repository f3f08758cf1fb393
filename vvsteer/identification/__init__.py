"""vvsteer.identification"""
