"""``Reproduction``: the numbers, claims and figure time series of one run of the protocol, with its
figures (``figures.FIGURES``), its report (``report.report``) and ``save``."""
from __future__ import annotations

from pathlib import Path

from .figures import FIGURES, plot_figure
from .report import report

__all__ = ["Reproduction"]


class Reproduction:
    """Results of ``reproduce``: ``results`` (JSON-ready), ``claims``, and figure time series.

    Parameters
    ----------
    results : dict
        Every number of the protocol (settings, configs, seeds, α = 1 optima, studies, timings).
    claims : list of dict
        The claims C1–C16 (``evaluate_claims``).
    timeseries : dict
        ``"<mechanism>@<α>"`` → signals of the first reported run (Figs. 3 and 4).
    """

    def __init__(self, results: dict, claims: list, timeseries: dict):
        self.results = results
        self.claims = claims
        self.timeseries = timeseries

    @property
    def n_holding(self) -> int:
        """Number of claims that hold."""
        return sum(c["holds"] for c in self.claims)

    def counts(self) -> dict:
        """Number of claims per verdict: {"holds": …, "fails": …, "undecided": …}."""
        return {v: sum(c["verdict"] == v for c in self.claims) for v in ("holds", "fails", "undecided")}

    def plot(self, name: str):
        """One figure by name.

        Parameters
        ----------
        name : str
            A key of ``FIGURES``.

        Returns
        -------
        matplotlib.figure.Figure
            The figure.
        """
        return plot_figure(name, self.results, self.timeseries)

    def save(self, out_dir) -> dict:
        """Write every figure, results.json, claims.json and report.md into ``out_dir`` (atomically).

        Parameters
        ----------
        out_dir : str or Path
            Output folder (created if missing).

        Returns
        -------
        dict
            Output name (figure name, ``"results"``, ``"claims"``, ``"report"``) → path written.
        """
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ...io import atomic_savefig, atomic_write_json, atomic_write_text, json_ready

        out = Path(out_dir)
        paths = {}
        for name in FIGURES:
            fig = self.plot(name)
            paths[name] = str(atomic_savefig(fig, out / f"{name}.png"))
            plt.close(fig)
        results = dict(self.results, figure_timeseries=self.timeseries)
        paths["results"] = str(atomic_write_json(out / "results.json", json_ready(results)))
        paths["claims"] = str(atomic_write_json(out / "claims.json", json_ready(self.claims)))
        paths["report"] = str(atomic_write_text(out / "report.md", self.report()))
        return paths

    def report(self) -> str:
        """Markdown report: options, α = 1 optimum, claims table with rules, timings (``report.report``)."""
        return report(self.results, self.claims)
