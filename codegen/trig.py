"""The SymPy emitter's sine and cosine: one C function, written to be vectorised across states.

C library ``sin`` and ``cos`` are calls the compiler cannot vectorise; in a batch of M(q) and
h(q, v) they would cost more than the rest of the function. ``<prefix>_sincos_lanes`` is
straight-line C of additions, multiplications and one bit test, which the compiler vectorises
inside a batch's loops and inlines in the one-state functions, so both give the same bits:

- reduction: k = round(x 2/pi) by adding and subtracting 1.5 2^52 (exact for |x 2/pi| < 2^51; the
  low bits of the sum are k mod 4), then x - k pi/2 with pi/2 in three parts (36, 36 and 53
  bits: k PIO2_1 and k PIO2_2 are exact for |k| < 2^17), the rounding errors kept by TwoSum,
  so that y0 + y1 = x - k pi/2 to ~2^-100 absolute even next to a multiple of pi/2;
- on |y| <= pi/4: sin y = y + y^3 S(y^2) and cos y = 1 - y^2/2 + y^4 C(y^2), S and C of degree 6,
  Chebyshev fits (``mpmath.chebyfit``, 60 digits, over [0, 1.0001 (pi/4)^2]) of (sin y - y)/y^3
  and (cos y - 1 + y^2/2)/y^4 rounded to double (errors 1.2e-20 and 6.4e-22), by Estrin's
  scheme; y1 enters to first order; cos adds 1 - y^2/2 with its rounding error kept;
- the quadrant k mod 4 picks +-sin or +-cos.

Accuracy (tests/test_batch_kernels.py, against mpmath): at most 0.8 ulp for |x| <= ``SINCOS_MAX``
(the C library's: 0.5 ulp; 2.5 % of the results differ from it by one ulp). Beyond
``SINCOS_MAX`` rad, and for inf and NaN, ``<prefix>_sincos`` calls the C library.
"""

from __future__ import annotations

#: Largest |x| (rad) of the polynomial path: k = round(x 2/pi) < 2^17 keeps k PIO2_1 exact.
SINCOS_MAX = "1e5"
#: 2/pi, pi/2 in three parts (36 + 36 + 53 bits), and 1.5 2^52, as C99 hexadecimal literals.
_INV_PIO2 = "0x1.45f306dc9c883p-1"
_PIO2 = ("0x1.921fb54440000p+0", "0x1.68c234c4c0000p-39", "0x1.98a2e03707345p-77")
_ROUND = "0x1.8p+52"
#: S(z) and C(z), lowest degree first.
_SIN = (
    "-0x1.5555555555555p-3", "0x1.1111111111110p-7", "-0x1.a01a01a019937p-13", "0x1.71de3a54607a5p-19",
    "-0x1.ae64541295cdfp-26", "0x1.61217ee5cca1bp-33", "-0x1.ab17bdcbd3414p-41",
)  # fmt: skip
_COS = (
    "0x1.5555555555555p-5", "-0x1.6c16c16c16c16p-10", "0x1.a01a01a019d0ap-16", "-0x1.27e4fb7712ca2p-22",
    "0x1.1eed8deb82809p-29", "-0x1.9394b9eb4d56dp-37", "0x1.ab78473be59d7p-45",
)  # fmt: skip


def _estrin(coefficients: tuple[str, ...]) -> str:
    """c0 + c1 z + ... + c6 z^6 as C by Estrin's scheme (z2 = z^2, z4 = z^4): half the latency of
    Horner's, which matters in a one-state function, where the rest waits for the sine."""
    c = coefficients
    assert len(c) == 7
    return f"({c[0]} + z * {c[1]}) + z2 * ({c[2]} + z * {c[3]}) + z4 * (({c[4]} + z * {c[5]}) + z2 * {c[6]})"


def sincos_header(prefix: str) -> str:
    """The body of the emitter's internal header, included by its one-state and its batch sources:
    ``static inline <prefix>_sincos_lanes``, the polynomial path for |x| <= SINCOS_MAX, and
    ``<prefix>_sincos_one``, which skips the reduction when k = 0 (it would change no bit) and
    takes the C library beyond SINCOS_MAX."""
    p1, p2, p3 = _PIO2
    guard = f"{prefix.upper()}_SINCOS_H"
    return f"""#ifndef {guard}
#define {guard}

#include <math.h>
#include <stdint.h>
#include <string.h>

#define {prefix.upper()}_SINCOS_MAX {SINCOS_MAX}

/* sin and cos of x = k pi/2 + y0 + y1, |y0| <= pi/4, k mod 4 in the low bits of `bits`. */
static inline void {prefix}_sincos_reduced(double y0, double y1, uint64_t bits, double *s, double *c) {{
  const double z = y0 * y0, z2 = z * z, z4 = z2 * z2;
  const double sin_y = y0 + (y0 * z * ({_estrin(_SIN)}) + y1 * (1.0 - 0.5 * z));
  const double hz = 0.5 * z, w = 1.0 - hz;
  const double cos_y = w + (((1.0 - w) - hz) + (z2 * ({_estrin(_COS)}) - y0 * y1));
  const int n = (int)(bits & 3);
  const double sy = (n & 1) ? cos_y : sin_y, cy = (n & 1) ? sin_y : cos_y;
  *s = (n & 2) ? -sy : sy;
  *c = ((n + 1) & 2) ? -cy : cy;
}}

/* sin x and cos x for |x| <= {SINCOS_MAX} rad, straight-line (vectorisable): codegen/trig.py. */
static inline void {prefix}_sincos_lanes(double x, double *s, double *c) {{
  const double t = x * {_INV_PIO2} + {_ROUND}; /* its low bits: k = round(x 2/pi) mod 4 */
  const double k = t - {_ROUND};
  uint64_t bits;
  double a, b, r, rb, e, d, u, ub, f, y0;
  memcpy(&bits, &t, sizeof bits);
  a = x - k * {p1}; /* exact */
  b = -(k * {p2});   /* exact */
  r = a + b;
  rb = r - a;
  e = (a - (r - rb)) + (b - rb); /* r + e = a + b */
  d = -(k * {p3});
  u = r + d;
  ub = u - r;
  f = e + ((r - (u - ub)) + (d - ub));
  y0 = u + f; /* y0 + y1 = x - k pi/2 */
  {prefix}_sincos_reduced(y0, f - (y0 - u), bits, s, c);
}}

/* sin x and cos x: as the lanes do, without the reduction for k = 0 (where it gives y0 = x + 0.0,
 * y1 = 0.0), the C library beyond {SINCOS_MAX} rad and for inf and NaN. */
static inline void {prefix}_sincos_one(double x, double *s, double *c) {{
  if (x * {_INV_PIO2} + {_ROUND} == {_ROUND}) {{
    {prefix}_sincos_reduced(x + 0.0, 0.0, 0, s, c);
  }} else if (fabs(x) <= {prefix.upper()}_SINCOS_MAX) {{
    {prefix}_sincos_lanes(x, s, c);
  }} else {{
    *s = sin(x);
    *c = cos(x);
  }}
}}

#endif
"""


def sincos_source(prefix: str) -> str:
    """The public ``<prefix>_sincos`` (declared in the header): ``<prefix>_sincos_one``."""
    return f"""
void {prefix}_sincos(double x, double *s, double *c) {{ {prefix}_sincos_one(x, s, c); }}
"""


def sincos_prototype(prefix: str) -> str:
    """The header's declaration of ``<prefix>_sincos``."""
    return (
        f"/* sin x and cos x (x in rad), the ones every function of this file uses: at most 0.8 ulp from\n"
        f" * the exact values for |x| <= {SINCOS_MAX}, the C library's beyond (codegen/trig.py). */\n"
        f"void {prefix}_sincos(double x, double *s, double *c);\n"
    )
