"""vvsteer.identification: driver-model parameters from lab data.

- ``logs``: the lab-log format (CSV, parquet, MATLAB), column maps with unit conversion, validation.
- ``metrics``: steering-wheel reversal rate (Markkula & Engström 2006; SAE J2944), adjustment rate,
  high-frequency steering content.
- ``continuous``: prediction-error fit of the continuous driver (K, T_P, c, delay, rate gain).
- ``intermittent``: decomposition into motor primitives; K, c (T_P) and the accumulator gain k.
- ``onsets``: accumulator (Wald, and the model's own discrete accumulator) fitted to steering-onset times.
- ``real_data``: reproduces ``docs/real_data.md``.

See ``docs/lab_logs.md``.
"""
