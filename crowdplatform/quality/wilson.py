"""Wilson score interval for a binomial proportion (seed 001, eq. 6-7).

The label-request API reports, next to a label's confidence ``p̂ = k / n`` (``k``
matches for the winning attribute out of ``n`` matches), the Wilson (1927) score
interval ``w- < p < w+``:

.. math::

    w^\\pm = \\frac{\\hat p + \\frac{z^2}{2n}
             \\pm z \\sqrt{\\frac{\\hat p (1 - \\hat p)}{n} + \\frac{z^2}{4 n^2}}}
            {1 + \\frac{z^2}{n}}

Note on the seed's typesetting: eq. 7 in seed 001 prints the radical without the
factor ``z`` in front of it. That is a typo: without it the interval would not
depend on ``z`` to first order and would not be Wilson's interval. We implement
Wilson's interval as published (Wilson 1927; Brown, Cai & DasGupta 2001), which
gives e.g. 8/10 at z = 1.96 -> (0.4902, 0.9433).

Edge cases (all deliberate, all tested):

* ``n == 0``: nothing is known, the interval is the whole range ``(0.0, 1.0)``.
* ``p̂ == 0``: the lower limit is exactly ``0.0`` (it is 0 mathematically; floating
  point would otherwise leave a tiny residue of either sign).
* ``p̂ == 1``: the upper limit is exactly ``1.0``.
* Both limits are clamped to ``[0, 1]``.
"""

from __future__ import annotations

import math
import operator
from statistics import NormalDist
from typing import SupportsIndex

__all__ = ["Z_95", "wilson_interval", "z_for_confidence"]

#: Two-sided z-score for a 95 % interval, as used by the paper (rounded, 1.96).
Z_95: float = 1.96


def z_for_confidence(confidence: float) -> float:
    """Two-sided z-score ``z_{α/2}`` for a confidence level ``1 - α``.

    Parameters
    ----------
    confidence : float
        Confidence level in the open interval (0, 1), e.g. ``0.95``.

    Returns
    -------
    float
        The standard normal quantile ``Φ⁻¹(1 - α/2)``; ``0.95`` gives 1.95996...

    Raises
    ------
    ValueError
        If ``confidence`` is not strictly between 0 and 1.
    """
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence!r}")
    return NormalDist().inv_cdf(0.5 + confidence / 2.0)


def wilson_interval(
    successes: SupportsIndex, n: SupportsIndex, z: float = Z_95
) -> tuple[float, float]:
    """Wilson score interval for ``successes`` out of ``n`` trials.

    Parameters
    ----------
    successes : int
        Number of successes ``k`` (for a label: matches for the winning attribute).
        ``0 <= successes <= n``.
    n : int
        Number of trials (for a label: all its matches). ``n >= 0``.
    z : float, default 1.96
        z-score of the interval, any finite ``z > 0``; see :func:`z_for_confidence`.

    Returns
    -------
    tuple of (float, float)
        ``(low, high)`` with ``0 <= low <= k/n <= high <= 1``. For ``n == 0`` the
        uninformative interval ``(0.0, 1.0)``; ``low`` is exactly ``0.0`` when
        ``successes == 0`` and ``high`` is exactly ``1.0`` when ``successes == n``.

    Raises
    ------
    ValueError
        If ``successes < 0``, ``n < 0``, ``successes > n``, or ``z`` is not a finite
        positive number.
    TypeError
        If ``successes`` or ``n`` is not an integer (``bool`` is refused too).
    """
    if isinstance(successes, bool) or isinstance(n, bool):
        raise TypeError("successes and n must be integers, not bool")
    k = operator.index(successes)
    total = operator.index(n)
    if not (isinstance(z, int | float) and math.isfinite(z) and z > 0):
        raise ValueError(f"z must be a finite number > 0, got {z!r}")
    if total < 0:
        raise ValueError(f"n must be >= 0, got {total}")
    if k < 0:
        raise ValueError(f"successes must be >= 0, got {k}")
    if k > total:
        raise ValueError(f"successes ({k}) must not exceed n ({total})")
    if total == 0:
        return (0.0, 1.0)

    z2 = float(z) * float(z)
    p_hat = k / total
    denom = 1.0 + z2 / total
    centre = (p_hat + z2 / (2.0 * total)) / denom
    radius = z * math.sqrt(p_hat * (1.0 - p_hat) / total + z2 / (4.0 * total * total)) / denom

    low = 0.0 if k == 0 else min(max(centre - radius, 0.0), 1.0)
    high = 1.0 if k == total else min(max(centre + radius, 0.0), 1.0)
    return (low, high)
