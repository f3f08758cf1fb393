"""vvsteer.comparisons"""
