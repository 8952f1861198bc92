"""The verdict of a frequency test that touches 1 where the loop has no gain: 1 - |K P|^2 rounds
to exactly 1 there (norm-optimal through an identified model at Nyquist), which is kept, not
learned, and not a divergence; a band above 1 still is."""

from ilc_core.verdict import judge


def test_a_contraction_of_exactly_one_at_one_frequency_converges_and_a_band_above_it_may_not():
    touching = judge("joint2", "identified", 1.0, 1250.0, [], [[2.0, 1250.0]], 0.707, None, None,
                     None)
    assert touching.verdict == "converges" and "kept, not learned" in touching.summary
    above = judge("joint2", "identified", 1.0 + 1e-6, 1250.0, [[1249.0, 1250.0]], [], 0.707,
                  None, None, None)
    assert above.verdict == "may_diverge"
    inside = judge("joint2", "nominal", 1.0 - 1e-12, 1250.0, [], [], 0.707, None, None, None)
    assert inside.verdict == "converges_monotonically"
    proven = judge("joint2", "identified", 1.0, 1250.0, [], [], 0.707, 1.0 - 1e-3, 1.0 - 1e-8,
                   22501)
    assert proven.verdict == "converges_monotonically"
