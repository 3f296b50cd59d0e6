/* wair_dare.cpp: the discrete algebraic Riccati equation of wair_hrom_mpc.h's terminal weight,
 *
 *     P = Q + F' P F - F' P G (R + G' P G)^-1 G' P F,
 *
 * by the structure-preserving doubling algorithm (SDA; Chu, Fan, Lin 2005, "A structure-preserving
 * doubling algorithm for discrete-time algebraic Riccati equations"): with A_0 = F, B_0 = G R^-1 G',
 * H_0 = Q and W_k = I + B_k H_k,
 *
 *     A_{k+1} = A_k W_k^-1 A_k,  B_{k+1} = B_k + A_k W_k^-1 B_k A_k',  H_{k+1} = H_k + A_k' H_k W_k^-1 A_k,
 *
 * H_k is the cost-to-go of 2^k steps of the Riccati recursion from P = Q, and converges
 * quadratically to the stabilising solution (linearly where the closed loop has an eigenvalue near
 * the unit circle). W_k is never singular (B_k, H_k are positive semi-definite, so the eigenvalues
 * of B_k H_k are >= 0). The answer is accepted only if it is finite and its residual of the
 * equation is within kResidualTol of |Q| + |F' P F|; else the equation is said unsolved (-1),
 * which wair_hrom_mpc.cpp maps to the stage weight, the rule of the Python reference
 * (wair.control.hrom_mpc_qp.PredictionQp.terminal_weight, SciPy's solve_discrete_are).
 *
 * Plain loops over row-major arrays, no Eigen: the equation is solved once per stance pair (tens of
 * microseconds), and Eigen's dynamic-size LU and products took 24 s of the build to compile.
 */
#include "wair_hrom_mpc.h"

#include <algorithm>
#include <cmath>
#include <utility>
#include <vector>

namespace {

constexpr int kMaxDoublings = 100;     // 2^100 steps of the recursion: convergence or failure
constexpr double kStepTol = 1e-15;     // relative change of H (Frobenius) that ends the doubling
constexpr double kResidualTol = 1e-9;  // relative residual of the equation that is accepted

// A row-major matrix.
struct Mat {
    int rows = 0, cols = 0;
    std::vector<double> v;
    Mat(int r, int c, double fill = 0.0) : rows(r), cols(c), v(static_cast<size_t>(r) * c, fill) {}
    Mat(int r, int c, const double *p) : rows(r), cols(c), v(p, p + static_cast<size_t>(r) * c) {}
    double &operator()(int i, int j) { return v[static_cast<size_t>(i) * cols + j]; }
    double operator()(int i, int j) const { return v[static_cast<size_t>(i) * cols + j]; }
};

// a b, a' b (ta) or a b' (tb).
Mat product(const Mat &a, const Mat &b, bool ta = false, bool tb = false) {
    const int n = ta ? a.cols : a.rows, k = ta ? a.rows : a.cols, m = tb ? b.rows : b.cols;
    Mat out(n, m);
    for (int i = 0; i < n; i++)
        for (int l = 0; l < k; l++) {
            const double ail = ta ? a(l, i) : a(i, l);
            if (ail == 0.0) continue;
            for (int j = 0; j < m; j++) out(i, j) += ail * (tb ? b(j, l) : b(l, j));
        }
    return out;
}

void add(Mat &a, const Mat &b) {
    for (size_t i = 0; i < a.v.size(); i++) a.v[i] += b.v[i];
}

void symmetrise(Mat &a) {
    for (int i = 0; i < a.rows; i++)
        for (int j = i + 1; j < a.cols; j++) a(i, j) = a(j, i) = 0.5 * (a(i, j) + a(j, i));
}

bool finite(const Mat &a) {
    return std::all_of(a.v.begin(), a.v.end(), [](double x) { return std::isfinite(x); });
}

// The Frobenius norm without overflow on the way (inf only beyond float64).
double norm(const Mat &a) {
    double scale = 0.0, sum = 0.0;
    for (double x : a.v) scale = std::max(scale, std::fabs(x));
    if (scale == 0.0 || !std::isfinite(scale)) return scale;
    for (double x : a.v) sum += (x / scale) * (x / scale);
    return scale * std::sqrt(sum);
}

// w^-1 b by Gaussian elimination with partial pivoting (w square, consumed); false if singular.
bool solve(Mat w, Mat &b) {
    const int n = w.rows;
    for (int k = 0; k < n; k++) {
        int p = k;
        for (int i = k + 1; i < n; i++)
            if (std::fabs(w(i, k)) > std::fabs(w(p, k))) p = i;
        if (!(w(p, k) != 0.0)) return false;
        if (p != k) {
            for (int j = 0; j < n; j++) std::swap(w(k, j), w(p, j));
            for (int j = 0; j < b.cols; j++) std::swap(b(k, j), b(p, j));
        }
        for (int i = k + 1; i < n; i++) {
            const double f = w(i, k) / w(k, k);
            for (int j = k; j < n; j++) w(i, j) -= f * w(k, j);
            for (int j = 0; j < b.cols; j++) b(i, j) -= f * b(k, j);
        }
    }
    for (int k = n - 1; k >= 0; k--)
        for (int j = 0; j < b.cols; j++) {
            double sum = b(k, j);
            for (int l = k + 1; l < n; l++) sum -= w(k, l) * b(l, j);
            b(k, j) = sum / w(k, k);
        }
    return true;
}

int dare(int n, int m, const double *f, const double *g, const double *q, const double *r, double *p, int *doublings) {
    const Mat fm(n, n, f), gm(n, m, g), qm(n, n, q);
    Mat a = fm, h = qm, gr = gm;  // A_k, H_k; G R^-1
    symmetrise(h);
    for (int i = 0; i < n; i++)
        for (int j = 0; j < m; j++) gr(i, j) /= r[j];
    Mat b = product(gr, gm, false, true);  // B_0 = G R^-1 G'
    int k = 0;
    bool converged = false;
    while (k < kMaxDoublings && !converged) {
        Mat w = product(b, h);
        for (int i = 0; i < n; i++) w(i, i) += 1.0;
        Mat v_a = a, v_b = b;  // W^-1 A, W^-1 B
        if (!solve(w, v_a) || !solve(w, v_b)) return -1;
        Mat h_next = product(product(a, h, true), v_a);
        add(h_next, h);
        add(b, product(product(a, v_b), a, false, true));
        a = product(a, v_a);
        symmetrise(h_next);
        symmetrise(b);
        if (!(finite(h_next) && finite(b) && finite(a))) return -1;
        Mat change = h_next;
        for (size_t i = 0; i < change.v.size(); i++) change.v[i] -= h.v[i];
        converged = norm(change) <= kStepTol * norm(h_next);
        h = std::move(h_next);
        k++;
    }
    if (doublings) *doublings = k;
    if (!converged) return -1;
    // The residual of the equation at H: Q + F'HF - F'HG (R + G'HG)^-1 G'HF - H.
    const Mat hg = product(h, gm), ftf = product(fm, product(h, fm), true);
    Mat s = product(gm, hg, true), gain = product(hg, fm, true);  // R + G'HG; G'HF, then the gain
    for (int j = 0; j < m; j++) s(j, j) += r[j];
    if (!solve(s, gain)) return -1;
    Mat residual = product(product(fm, hg, true), gain);
    for (size_t i = 0; i < residual.v.size(); i++) residual.v[i] = qm.v[i] + ftf.v[i] - residual.v[i] - h.v[i];
    if (!(finite(ftf) && finite(residual))) return -1;
    if (!(norm(residual) <= kResidualTol * (norm(qm) + norm(ftf)))) return -1;
    std::copy(h.v.begin(), h.v.end(), p);
    return 0;
}

bool all_finite(const double *x, long count) {
    for (long i = 0; i < count; i++)
        if (!std::isfinite(x[i])) return false;
    return true;
}

}  // namespace

extern "C" int wair_dare(int n, int m, const double *f, const double *g, const double *q, const double *r_diag,
                         double *p, int *doublings) {
    if (n < 1 || m < 1 || !f || !g || !q || !r_diag || !p) return -1;
    if (!(all_finite(f, 1L * n * n) && all_finite(g, 1L * n * m) && all_finite(q, 1L * n * n))) return -1;
    for (int j = 0; j < m; j++)
        if (!(r_diag[j] > 0 && std::isfinite(r_diag[j]))) return -1;
    try {
        return dare(n, m, f, g, q, r_diag, p, doublings);
    } catch (...) {  // no memory
        return -1;
    }
}
