"""Kalman-filter perception: the Nash & Cole style yaw-rate estimator (the paper's scheme (c)).

Exact relations to the paper's static cue integration (tested in ``tests/model/test_kalman.py``): a
flat prior (σ_u → ∞) gives Eqs. 2–3 (W = 0.5/0.5 for equal σ); H_ves = α (``alpha_hat="alpha"``) is
mechanism (B); adapting R_ves from the residuals (``R_adaptation="paper"``,
``vvsteer.model.adaptation.simulate_R_adapted``) is mechanism (A).

Modules: ``options`` (``KalmanOptions``), ``design`` (internal model, Q and R), ``gains`` (DARE, flat
prior, filterpy), ``realise`` (the engine's form, ``estimator_matrices``), ``reference`` (the filterpy
estimator class), ``analysis`` (perceived gain and noise).

Reference: Nash & Cole (2018), Vehicle System Dynamics 56(5):689–718, doi:10.1080/00423114.2017.1326615.
"""
from .analysis import estimate_noise_sd, perceived_gain
from .design import (EPS_Q, InternalModel, internal_model, kalman_options, measurement_noise, process_noise,
                     resolve_alpha_hat, two_cues_only)
from .gains import estimator_gain, filterpy_gain, flat_prior_gain, make_filterpy, steady_state_gain
from .options import KALMAN_OPTIONS, KalmanOptions
from .realise import engine_form, estimator_matrices
from .reference import KalmanYawRateEstimator, gain_convergence_time_s, kalman_step_numpy

__all__ = ["EPS_Q", "KALMAN_OPTIONS", "InternalModel", "KalmanOptions", "KalmanYawRateEstimator", "engine_form",
           "estimate_noise_sd", "estimator_gain", "estimator_matrices", "filterpy_gain", "flat_prior_gain",
           "gain_convergence_time_s", "internal_model", "kalman_options", "kalman_step_numpy", "make_filterpy",
           "measurement_noise", "perceived_gain", "process_noise", "resolve_alpha_hat", "steady_state_gain",
           "two_cues_only"]
