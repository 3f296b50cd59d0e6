/* Links the generated C with nothing but the C standard library and prints M and h of one
 * state from both emitters, for tests/test_codegen.py to compare with the Python API. */
#include <stdio.h>
#include <stdlib.h>

#include "sympy/wair_sympy.h"
#include "casadi/wair_casadi.h"

int main(int argc, char **argv) {
    double q[6], v[6], p[64], M[36], h[6];
    int np = argc - 13;
    if (argc < 14 || np > 64) {
        fprintf(stderr, "usage: standalone q0..q5 v0..v5 p...\n");
        return 2;
    }
    for (int i = 0; i < 6; i++) q[i] = atof(argv[1 + i]);
    for (int i = 0; i < 6; i++) v[i] = atof(argv[7 + i]);
    for (int i = 0; i < np; i++) p[i] = atof(argv[13 + i]);
    wair_sympy_mass_matrix_and_bias(q, v, p, M, h);
    for (int i = 0; i < 36; i++) printf("%.17g ", M[i]);
    for (int i = 0; i < 6; i++) printf("%.17g ", h[i]);
    printf("\n");
    wair_casadi_mass_matrix_and_bias(q, v, p, M, h);
    for (int i = 0; i < 36; i++) printf("%.17g ", M[i]);
    for (int i = 0; i < 6; i++) printf("%.17g ", h[i]);
    printf("\n");
    return 0;
}
