"""The verdict of one certificate entry, and the sentence that says why.

  'converges_monotonically'  lifted sigma_max < 1 (or, without a lifted test, contraction < 1
                             everywhere);
  'converges'                spectral radius < 1 and contraction < 1, but sigma_max >= 1 (edge
                             transients), or a spectral radius of exactly 1 (marginal: a memory
                             sample the learning signal never sees is kept, not learned), or a
                             contraction of 1 at isolated frequencies (no gain there) and no
                             lifted proof;
  'may_diverge'              spectral radius > 1, or contraction > 1 somewhere and no lifted proof
                             of monotone convergence (expect growth in that band).
"""

from __future__ import annotations

import dataclasses
from typing import Optional, Sequence

VERDICTS = ("converges_monotonically", "converges", "may_diverge")
# |rho - 1| below this is "marginal": typically the first or last samples of a delayed loop,
# which no recorded signal can correct, kept (not learned) by a memory filter of gain 1 there.
MARGINAL = 1e-9


@dataclasses.dataclass(frozen=True)
class Judgement:
    verdict: str
    summary: str


def format_bands(bands) -> str:
    return ", ".join(f"{low:.4g}-{high:.4g} Hz" for low, high in bands)


def judge(name: str, model: str, peak: float, peak_hz: float, above_1: Sequence,
          above_margin: Sequence, margin: float, rho: Optional[float], sigma: Optional[float],
          n_samples: Optional[int], unstable: str = "") -> Judgement:
    """Verdict and one-line summary of an entry from its frequency test (refined peak, bands) and
    its lifted figures (None when the lifted test did not run). ``unstable``: why the plant model
    itself is unstable (then |M - L P(jw)| means nothing: the loop diverges without learning)."""
    # a contraction of 1 (to rounding) at isolated frequencies and above it nowhere: where the
    # loop has no gain (a hold's zero at Nyquist, an identified numerator's zero) nothing is
    # learned and nothing grows; 1 - |K P|^2 rounds to exactly 1 there
    frequency_marginal = not peak < 1.0 and peak <= 1.0 + MARGINAL and not above_1
    frequency_ok = peak < 1.0 or frequency_marginal
    marginal = rho is not None and abs(rho - 1.0) <= MARGINAL
    if unstable:
        verdict = "may_diverge"
        reason = (f"the plant model is unstable ({unstable}): its loop diverges whatever the "
                  "learning does")
    elif rho is not None and rho > 1.0 + MARGINAL:
        verdict = "may_diverge"
        reason = (f"the lifted {n_samples}-sample map has spectral radius {rho:.4g} >= 1"
                  + ("" if not above_1 else f"; contraction above 1 in {format_bands(above_1)}")
                  + ("" if above_1
                     else " although the frequency test passes: the trial edges (padding) "
                          "cause it"))
    elif sigma is not None and sigma < 1.0:
        verdict = "converges_monotonically"
        reason = f"lifted sigma_max {sigma:.4g} < 1"
        if not frequency_ok:
            reason += (f" for {n_samples} samples, but the contraction exceeds 1 in "
                       f"{format_bands(above_1)}: a longer trial may diverge")
    elif not frequency_ok:
        verdict = "may_diverge"
        reason = (f"contraction reaches {peak:.4g} at {peak_hz:.5g} Hz, above 1 in "
                  f"{format_bands(above_1)}")
        if marginal:
            reason += " (lifted spectral radius 1, marginal)"
        elif rho is not None:
            reason += (f" (lifted spectral radius {rho:.4g} < 1: converges in theory after "
                       "transient growth)")
    elif sigma is not None and rho is None:
        verdict = "converges"
        reason = (f"contraction < 1 at every frequency (max {peak:.4g} at {peak_hz:.5g} Hz); "
                  f"lifted sigma_max {sigma:.4g} >= 1 (edge transients), spectral radius not "
                  "determined")
    elif sigma is not None:
        verdict = "converges"
        reason = (f"spectral radius {rho:.4g} < 1 but sigma_max {sigma:.4g} >= 1: the error can "
                  f"grow for a few trials (edge transients) before it converges")
        if marginal:
            reason = ("spectral radius 1 (marginal): a memory direction the learning signal "
                      "cannot correct is kept at gain 1 (typically the first or last samples of "
                      "a delayed loop; whatever the learning filter adds there accumulates trial "
                      f"after trial); sigma_max {sigma:.4g}")
    elif frequency_marginal:
        verdict = "converges"
        reason = (f"contraction reaches 1 (to rounding) at {peak_hz:.5g} Hz and exceeds it "
                  "nowhere: the error there is kept, not learned")
    else:
        verdict = "converges_monotonically"
        reason = f"contraction < 1 at every frequency (max {peak:.4g} at {peak_hz:.5g} Hz)"
    if above_margin and verdict != "may_diverge":
        reason += f"; margin {margin:.3g} exceeded in {format_bands(above_margin)}"
    return Judgement(verdict, f"{name} [{model}]: {verdict.replace('_', ' ')}: {reason}")
