"""vvsteer.identification: driver-model parameters from lab data.

- ``logs``: the lab-log format (CSV, parquet, MATLAB), column maps with unit conversion, validation.
- ``metrics``: steering-wheel reversal rate (Markkula & Engström 2006; SAE J2944), adjustment rate,
  high-frequency steering content.
- ``continuous``: prediction-error fit of the continuous driver (K, T_P, c, delay, rate gain).
- ``intermittent``: decomposition into motor primitives; K, c (T_P) and the accumulator gain k.
- ``likelihood``: the fits' Gaussian observation models: log-likelihood, AIC/BIC, Hessian standard errors,
  profile-likelihood, bootstrap or Wald intervals.
- ``batch``: several models on one log (ΔAIC, ΔBIC, Akaike weights) and many logs at once (per-participant
  tables, pooled estimates).
- ``onsets``: accumulator (Wald, and the model's own discrete accumulator) fitted to steering-onset times.
- ``real_data``: reproduces ``docs/real_data.md``.

:func:`fit` is the single entry point of the two model fits (what ``vvsteer fit`` runs). See
``docs/lab_logs.md``.
"""
from __future__ import annotations

import os

__all__ = ["FIT_MODELS", "fit"]

#: The driver models :func:`fit` can fit, with their default free parameters.
FIT_MODELS = {"continuous": ("K", "T_P", "c"), "intermittent": ("K", "c")}


def fit(log, model: str = "continuous", free=None, config=None, **options):
    """Fit the continuous or the intermittent driver model to a lab log.

    Dispatches to :func:`vvsteer.identification.continuous.fit_continuous` (prediction error of the
    steering rate, paper §2.2) or :func:`vvsteer.identification.intermittent.fit_intermittent`
    (adjustment amplitudes and timing, paper §2.1.2), as ``vvsteer fit LOG --model MODEL`` does.

    Parameters
    ----------
    log : LabLog or str or os.PathLike
        The log, or the path of a ``.csv``, ``.parquet`` or ``.mat`` file with canonical columns,
        read with :func:`vvsteer.identification.logs.read_log` (see ``docs/lab_logs.md``).
    model : {"continuous", "intermittent"}, optional
        The driver model to fit (default ``"continuous"``).
    free : str or sequence of str, optional
        Free parameters, e.g. ``"K,T_P,c"``. Continuous: some of K (gain K [s]), T_P (preview time
        T_P [s]), c (perceived-yaw-rate gain c = W_vis + W_ves·α [-]), delay (τ [s]), rate_gain
        (g [1/s]); default K, T_P, c. Intermittent: some of K, c, T_P; the accumulator gain k
        [1/(rad·s)] is always fitted; default K, c.
    config : SteeringConfig, optional
        Values of the parameters that are not free (default ``SteeringConfig(driver=model)``);
        its ``driver`` is set to ``model``.
    **options
        Passed on to the fitter: ``initial``, ``path``, ``omega_star_mode``, ``ci`` (``"profile"``,
        ``"bootstrap"``, ``"wald"``, ``"none"``), ``level``, ``n_boot``, ``seed`` for both; ``bounds``,
        ``t_range_s`` (continuous); ``tol_rad_s``, ``window``, ``min_amplitude_rad`` (intermittent).

    Returns
    -------
    FitResult
        Estimates with standard errors from the Hessian of the log-likelihood and 95 % intervals
        (``ci``), ``loglik``, ``aic``, ``bic``, ``n_params``, ``at_bound``, ``converged``, the variance
        accounted for, the data behind the fit (``plot()``, ``to_json_dict()``).

    Raises
    ------
    ValueError
        For an unknown model or free parameter, or a log the fit cannot use.

    Examples
    --------
    The steering gain K of a simulated drive of the continuous driver (K = 2.04 s), from its log file:

    >>> import tempfile
    >>> from pathlib import Path
    >>> from vvsteer import SteeringConfig, fit, simulate
    >>> from vvsteer.io import TIMESERIES_COLUMNS, atomic_write_csv
    >>> cfg = SteeringConfig(driver="continuous", alpha=0.6, n_cones=4)
    >>> ts = simulate(cfg, n_runs=1, seed=3, record=True).timeseries[0]
    >>> tmp = tempfile.TemporaryDirectory()
    >>> path = atomic_write_csv(Path(tmp.name) / "drive.csv", {c: ts[c] for c in TIMESERIES_COLUMNS})
    >>> result = fit(path, model="continuous", free="K", config=cfg)
    >>> result.free, round(result.values["K_s"], 1)
    (('K',), 2.0)
    >>> tmp.cleanup()
    """
    if model not in FIT_MODELS:
        raise ValueError(f"model={model!r}; expected one of {sorted(FIT_MODELS)}")
    if isinstance(log, (str, os.PathLike)):
        from .logs import read_log

        log = read_log(log)
    if config is None:
        from vvsteer.model import SteeringConfig

        config = SteeringConfig(driver=model)
    elif config.driver != model:
        config = config.replace(driver=model)
    if free is None:
        free = FIT_MODELS[model]
    if model == "continuous":
        from .continuous import fit_continuous

        return fit_continuous(log, free, config=config, **options)
    from .intermittent import fit_intermittent

    return fit_intermittent(log, free, config=config, **options)
