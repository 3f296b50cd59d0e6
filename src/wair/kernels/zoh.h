/* The exact zero-order hold of a linear model (zoh.c). */
#ifndef WAIR_ZOH_H
#define WAIR_ZOH_H

/* F = e^{A dt} and Phi = int_0^dt e^{A s} ds of the n x n row-major A; `work` holds 3 n^2 doubles.
 * Returns 0, or -1 if ||A dt|| is not finite or too large to scale (the result would overflow). */
int wair_zoh_series(int n, const double *a, double dt, double *f, double *phi, double *work);

#endif
