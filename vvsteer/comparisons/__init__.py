"""The studies built on the model, each with a result object (``.plot()``, ``.save(dir)``) and a command.

- ``reproduce``: the paper's whole simulation study and its claims C1–C16 (``vvsteer reproduce``);
- ``kalman_vs_cue``: Kalman-filter perception and an LQG driver against cue integration
  (``vvsteer kalman-vs-cue``);
- ``motion_cueing``: yaw-washout settings closest to full motion (``vvsteer motion-cueing``), on the linear
  loop of ``cueing_loop``;
- ``frequency``: frequency responses and loop margins against α (``vvsteer freq``).

Each ``comparisons/<study>.py`` script at the repository root runs the same command with the same options.
"""
#: The studies are the submodules above (imported on use: some need casadi); nothing is re-exported here.
__all__: list = []
