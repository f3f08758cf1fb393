"""vvsteer: visual-vestibular steering models for driving-simulator research.

Implements Markkula, Romano, Waldram, Giles, Mole & Wilkie, "Modelling visual-vestibular
integration and behavioural adaptation in the driving simulator" (DSC 2018; TRF 66, 2019).
"""
__version__ = "0.1.0"
