// Lemma 3's per-sample work on blocks of S samples side by side, once each sample's kinematics are
// known: the models' velocities and passes (blockVelocities, blockPasses) and the terms' linear
// algebra (blockTerms).
//
// Included by lemma3.cpp twice, inside two namespaces: once for the build's default instruction set,
// once under `#pragma GCC target("avx2")` where the compiler has it (the CPU is asked at run time).
// Plain arrays of doubles, the sample, matrix or run index innermost, so that each loop runs across
// the samples in SIMD lanes; every lane does the same operations in the same order in both copies
// (AVX2 without FMA), so the two give the same bits. The types (Parameters, Chain, KinematicsBlock,
// Block, Tridiagonals, Wanted) are lemma3.cpp's, declared once outside.

/// The momentum (f_lin, f_ang) = Y (v_lin, v_ang) of every lane's body Y with parameters (m, h, I)
/// (Parameters), all in one frame: (m v_lin - h x v_ang, h x v_lin + I v_ang); I is
/// symmetric, stored xx, xy, xz, yy, yz, zz. v and f hold (linear, angular) as rows 0-2, 3-5.
template<int S>
inline void blockMomentum(const double (&m)[S], const double (&h)[3][S], const double (&I)[6][S],
                          const double (&v)[6][S], double (&f)[6][S])
{
  for (int s = 0; s < S; ++s)
  {
    const double vx = v[0][s], vy = v[1][s], vz = v[2][s], wx = v[3][s], wy = v[4][s], wz = v[5][s];
    const double hx = h[0][s], hy = h[1][s], hz = h[2][s];
    f[0][s] = m[s] * vx - (hy * wz - hz * wy);
    f[1][s] = m[s] * vy - (hz * wx - hx * wz);
    f[2][s] = m[s] * vz - (hx * wy - hy * wx);
    f[3][s] = (hy * vz - hz * vy) + (I[0][s] * wx + I[1][s] * wy + I[2][s] * wz);
    f[4][s] = (hz * vx - hx * vz) + (I[1][s] * wx + I[3][s] * wy + I[4][s] * wz);
    f[5][s] = (hx * vy - hy * vx) + (I[2][s] * wx + I[4][s] * wy + I[5][s] * wz);
  }
}

/// The world spatial velocity ov_i = ov_parent + J_c v_c and the world spatial acceleration at
/// qdd = 0 minus gravity, oa_i = oa_parent + (ov_i x J_c) v_c with oa_0 = -g, of every joint i (column
/// c) and lane, into k.ov, k.oa, from the block's world Jacobian columns and joint velocities (the
/// time derivative of a world column J_c is ov_i x J_c; x is the motion cross product
/// (v_lin, w) x (m_lin, m_ang) = (w x m_lin + v_lin x m_ang, w x m_ang)).
template<int N, int S>
void blockVelocities(const Chain<N> & chain, KinematicsBlock<N, S> & k)
{
  for (int x = 0; x < 6; ++x) // the universe: at rest, accelerating at -g
    for (int s = 0; s < S; ++s)
    {
      k.ov[0][x][s] = 0.;
      k.oa[0][x][s] = -chain.gravity[x];
    }
  for (int i = 1; i <= N; ++i)
  {
    const int p = chain.parent[i], c = chain.column[i];
    const auto &J = k.J[c], &op = k.ov[p], &ap = k.oa[p];
    auto &ov = k.ov[i], &oa = k.oa[i];
    const auto & v = k.v[c];
    for (int x = 0; x < 6; ++x)
      for (int s = 0; s < S; ++s)
        ov[x][s] = op[x][s] + J[x][s] * v[s];
    for (int s = 0; s < S; ++s)
    {
      const double vx = ov[0][s], vy = ov[1][s], vz = ov[2][s], wx = ov[3][s], wy = ov[4][s], wz = ov[5][s];
      const double lx = J[0][s], ly = J[1][s], lz = J[2][s], ax = J[3][s], ay = J[4][s], az = J[5][s];
      oa[0][s] = ap[0][s] + ((wy * lz - wz * ly) + (vy * az - vz * ay)) * v[s];
      oa[1][s] = ap[1][s] + ((wz * lx - wx * lz) + (vz * ax - vx * az)) * v[s];
      oa[2][s] = ap[2][s] + ((wx * ly - wy * lx) + (vx * ay - vy * ax)) * v[s];
      oa[3][s] = ap[3][s] + (wy * az - wz * ay) * v[s];
      oa[4][s] = ap[4][s] + (wz * ax - wx * az) * v[s];
      oa[5][s] = ap[5][s] + (wx * ay - wy * ax) * v[s];
    }
  }
}

/// Lambda (into *L unless L is null) and Gamma = rnea(q, v, 0) (into G) of every lane, for the
/// chain's bodies P (body `payload` at P + t[s] dP in lane s) at the kinematics k: the world-frame
/// recursions of Pinocchio's crba (WORLD convention) and rnea over the stored placements. Each body's
/// parameters are moved into the world frame by its placement (R, p): h' = R h + m p,
/// I' = R I R^T + (2 a.p + m |p|^2) 1 - a p^T - p a^T - m p p^T with a = R h; its force is
/// f_i = oY_i oa_i + ov_i x* (oY_i ov_i). Backwards, the subtree's parameters Yc_i and force fc_i are
/// sums (one frame), Gamma_c = J_c . fc_i and Lambda(c', c) = J_c' . (Yc_i J_c) for the column c of
/// joint i and c' of its supports (upper triangle, mirrored; armature on the diagonal, as crba adds it).
template<int N, int S>
void blockPasses(const Chain<N> & chain, int payload, const Parameters & dP, const double (&t)[S],
                 const KinematicsBlock<N, S> & k, double (*L)[N][N][S], double (&G)[N][S])
{
  double m[N + 1][S], h[N + 1][3][S], I[N + 1][6][S], f[N + 1][6][S]; // per body: world parameters and force
  if (L)
    for (auto & row : *L)
      for (auto & lanes : row)
        std::fill(std::begin(lanes), std::end(lanes), 0.);
  for (int i = 1; i <= N; ++i)
  {
    const Parameters & P = chain.body[i];
    double bm[S], bh[3][S], bI[6][S]; // the body's parameters, body frame
    for (int s = 0; s < S; ++s)
    {
      const double w = i == payload ? t[s] : 0.;
      bm[s] = P.m + w * dP.m;
      for (int c = 0; c < 3; ++c)
        bh[c][s] = P.h[c] + w * dP.h[c];
      for (int c = 0; c < 6; ++c)
        bI[c][s] = P.I[c] + w * dP.I[c];
    }
    const auto & R = k.R[i];
    const auto & p = k.p[i];
    for (int s = 0; s < S; ++s)
    {
      const double a0 = R[0][s] * bh[0][s] + R[1][s] * bh[1][s] + R[2][s] * bh[2][s];
      const double a1 = R[3][s] * bh[0][s] + R[4][s] * bh[1][s] + R[5][s] * bh[2][s];
      const double a2 = R[6][s] * bh[0][s] + R[7][s] * bh[1][s] + R[8][s] * bh[2][s];
      const double p0 = p[0][s], p1 = p[1][s], p2 = p[2][s], ms = bm[s];
      m[i][s] = ms;
      h[i][0][s] = a0 + ms * p0;
      h[i][1][s] = a1 + ms * p1;
      h[i][2][s] = a2 + ms * p2;
      double RI[3][3]; // R I
      const double Ib[3][3] = {{bI[0][s], bI[1][s], bI[2][s]}, {bI[1][s], bI[3][s], bI[4][s]}, {bI[2][s], bI[4][s], bI[5][s]}};
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
          RI[r][c] = R[3 * r][s] * Ib[0][c] + R[3 * r + 1][s] * Ib[1][c] + R[3 * r + 2][s] * Ib[2][c];
      const double a[3] = {a0, a1, a2}, pv[3] = {p0, p1, p2};
      const double diag = 2. * (a0 * p0 + a1 * p1 + a2 * p2) + ms * (p0 * p0 + p1 * p1 + p2 * p2);
      constexpr int row[6] = {0, 0, 0, 1, 1, 2}, col[6] = {0, 1, 2, 1, 2, 2};
      for (int e = 0; e < 6; ++e)
      {
        const int r = row[e], c = col[e];
        const double rir = RI[r][0] * R[3 * c][s] + RI[r][1] * R[3 * c + 1][s] + RI[r][2] * R[3 * c + 2][s];
        I[i][e][s] = rir + (r == c ? diag : 0.) - (a[r] * pv[c] + pv[r] * a[c] + ms * pv[r] * pv[c]);
      }
    }
    double mo[6][S], ma[6][S]; // Y ov, Y oa
    blockMomentum(m[i], h[i], I[i], k.ov[i], mo);
    blockMomentum(m[i], h[i], I[i], k.oa[i], ma);
    const auto & v = k.ov[i];
    for (int s = 0; s < S; ++s) // f = Y oa + ov x* (Y ov), with ov x* (fl, fa) = (w x fl, w x fa + vl x fl)
    {
      const double vx = v[0][s], vy = v[1][s], vz = v[2][s], wx = v[3][s], wy = v[4][s], wz = v[5][s];
      const double lx = mo[0][s], ly = mo[1][s], lz = mo[2][s], ax = mo[3][s], ay = mo[4][s], az = mo[5][s];
      f[i][0][s] = ma[0][s] + (wy * lz - wz * ly);
      f[i][1][s] = ma[1][s] + (wz * lx - wx * lz);
      f[i][2][s] = ma[2][s] + (wx * ly - wy * lx);
      f[i][3][s] = ma[3][s] + (wy * az - wz * ay) + (vy * lz - vz * ly);
      f[i][4][s] = ma[4][s] + (wz * ax - wx * az) + (vz * lx - vx * lz);
      f[i][5][s] = ma[5][s] + (wx * ay - wy * ax) + (vx * ly - vy * lx);
    }
  }
  for (int i = N; i > 0; --i)
  {
    const int c = chain.column[i];
    const auto & Jc = k.J[c];
    for (int s = 0; s < S; ++s)
    {
      double g = 0.;
      for (int r = 0; r < 6; ++r)
        g += Jc[r][s] * f[i][r][s];
      G[c][s] = g;
    }
    if (L)
    {
      double F[6][S]; // Yc_i J_c
      blockMomentum(m[i], h[i], I[i], Jc, F);
      for (int d = 0; d < chain.depth[i]; ++d)
      {
        const int r = chain.column[chain.supports[i][d]];
        if (r > c)
          continue;
        for (int s = 0; s < S; ++s)
        {
          double e = 0.;
          for (int x = 0; x < 6; ++x)
            e += k.J[r][x][s] * F[x][s];
          (*L)[r][c][s] = e;
        }
      }
    }
    const int parent = chain.parent[i];
    if (parent > 0)
      for (int s = 0; s < S; ++s)
      {
        m[parent][s] += m[i][s];
        for (int x = 0; x < 3; ++x)
          h[parent][x][s] += h[i][x][s];
        for (int x = 0; x < 6; ++x)
        {
          I[parent][x][s] += I[i][x][s];
          f[parent][x][s] += f[i][x][s];
        }
      }
  }
  if (!L)
    return;
  for (int r = 0; r < N; ++r)
    for (int c = 0; c <= r; ++c)
      for (int s = 0; s < S; ++s)
        (*L)[r][c][s] = r == c ? (*L)[r][r][s] + chain.armature[r] : (*L)[c][r][s];
}

/// Lambda = F F^T (Cholesky, F lower triangular) of every lane of b.L into F; b.spd[s] false where a
/// pivot is not positive (or NaN): that lane's terms are then not read.
template<int N, int S>
void blockCholesky(Block<N, S> & b, double (&F)[N][N][S])
{
  for (int s = 0; s < S; ++s)
    b.spd[s] = true;
  for (int j = 0; j < N; ++j)
  {
    double d[S], inv[S];
    for (int s = 0; s < S; ++s)
      d[s] = b.L[j][j][s];
    for (int k = 0; k < j; ++k)
      for (int s = 0; s < S; ++s)
        d[s] -= F[j][k][s] * F[j][k][s];
    for (int s = 0; s < S; ++s)
    {
      b.spd[s] = b.spd[s] & (d[s] > 0.);
      F[j][j][s] = std::sqrt(d[s]);
      inv[s] = 1. / F[j][j][s];
    }
    for (int i = j + 1; i < N; ++i)
    {
      double a[S];
      for (int s = 0; s < S; ++s)
        a[s] = b.L[i][j][s];
      for (int k = 0; k < j; ++k)
        for (int s = 0; s < S; ++s)
          a[s] -= F[i][k][s] * F[j][k][s];
      for (int s = 0; s < S; ++s)
        F[i][j][s] = a[s] * inv[s];
    }
  }
}

/// W = F^-1 of the lower triangular F (lower triangle; the upper is not written).
template<int N, int S>
void blockLowerInverse(const double (&F)[N][N][S], double (&W)[N][N][S])
{
  for (int j = 0; j < N; ++j)
    for (int s = 0; s < S; ++s)
      W[j][j][s] = 1. / F[j][j][s];
  for (int j = 0; j < N; ++j)
    for (int i = j + 1; i < N; ++i)
    {
      double a[S] = {};
      for (int k = j; k < i; ++k)
        for (int s = 0; s < S; ++s)
          a[s] += F[i][k][s] * W[k][j][s];
      for (int s = 0; s < S; ++s)
        W[i][j][s] = -a[s] * W[i][i][s];
    }
}

/// The terms of Gamma and Gamma_hat (PHI, INV_PHI, INV_PHI_WEIGHTED) of every lane into r, with
/// b = Lambda^-1 (Gamma_hat - Gamma) = W^T W dG.
template<int N, int S>
void blockGammaTerms(const Block<N, S> & b, const double (&W)[N][N][S], double (&r)[LEMMA3_TERM_COUNT][S])
{
  double dG[N][S], y[N][S], x[N][S];
  for (int i = 0; i < N; ++i)
    for (int s = 0; s < S; ++s)
      dG[i][s] = b.Gh[i][s] - b.G[i][s];
  for (int i = 0; i < N; ++i) // y = W dG
  {
    double a[S] = {};
    for (int k = 0; k <= i; ++k)
      for (int s = 0; s < S; ++s)
        a[s] += W[i][k][s] * dG[k][s];
    for (int s = 0; s < S; ++s)
      y[i][s] = a[s];
  }
  for (int i = 0; i < N; ++i) // x = W^T y
  {
    double a[S] = {};
    for (int k = i; k < N; ++k)
      for (int s = 0; s < S; ++s)
        a[s] += W[k][i][s] * y[k][s];
    for (int s = 0; s < S; ++s)
      x[i][s] = a[s];
  }
  double phi[S] = {}, inv_phi[S] = {}, weighted[S] = {};
  for (int i = 0; i < N; ++i)
  {
    double a[S] = {}; // (Lambda_hat x)(i)
    for (int k = 0; k < N; ++k)
      for (int s = 0; s < S; ++s)
        a[s] += b.Lh[i][k][s] * x[k][s];
    for (int s = 0; s < S; ++s)
    {
      weighted[s] += x[i][s] * a[s];
      phi[s] += dG[i][s] * dG[i][s];
      inv_phi[s] += x[i][s] * x[i][s];
    }
  }
  for (int s = 0; s < S; ++s)
  {
    r[INV_PHI_WEIGHTED][s] = std::sqrt(std::max(weighted[s], 0.));
    r[PHI][s] = std::sqrt(phi[s]);
    r[INV_PHI][s] = std::sqrt(inv_phi[s]);
  }
}

/// The lower triangles of the Symmetric matrices of every lane into A (tridiagonalize's layout, matrix
/// k of lane s at k * S + s), from b.L (Lambda), b.Lh and W = L^-1 (Lambda = L L^T): with
/// P = W Lambda_hat and X = W^T P = Lambda^-1 Lambda_hat, L^-1 Lambda_hat L^-T = P W^T,
/// sym(X) and E^T E with E = I - X.
template<int N, int S>
void blockSymmetric(const Block<N, S> & b, const double (&W)[N][N][S], double (&A)[N][N][SYMMETRIC_COUNT * S])
{
  const auto &L = b.L, &Lh = b.Lh;
  double P[N][N][S], X[N][N][S];
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j)
    {
      double a[S] = {};
      for (int k = 0; k <= i; ++k)
        for (int s = 0; s < S; ++s)
          a[s] += W[i][k][s] * Lh[k][j][s];
      for (int s = 0; s < S; ++s)
        P[i][j][s] = a[s];
    }
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j)
    {
      double a[S] = {};
      for (int k = i; k < N; ++k)
        for (int s = 0; s < S; ++s)
          a[s] += W[k][i][s] * P[k][j][s];
      for (int s = 0; s < S; ++s)
        X[i][j][s] = a[s];
    }
  for (int i = 0; i < N; ++i)
    for (int j = 0; j <= i; ++j)
    {
      double c[S] = {}; // (P W^T)(i, j)
      for (int k = 0; k <= j; ++k)
        for (int s = 0; s < S; ++s)
          c[s] += P[i][k][s] * W[j][k][s];
      for (int s = 0; s < S; ++s)
      {
        A[i][j][LAMBDA * S + s] = L[i][j][s];
        A[i][j][CONGRUENT * S + s] = c[s];
        A[i][j][SYM * S + s] = 0.5 * (X[i][j][s] + X[j][i][s]);
        A[i][j][ESTIMATE * S + s] = Lh[i][j][s];
        A[i][j][DIFFERENCE * S + s] = Lh[i][j][s] - L[i][j][s];
      }
    }
  for (int i = 0; i < N; ++i) // X <- E = I - X
    for (int j = 0; j < N; ++j)
      for (int s = 0; s < S; ++s)
        X[i][j][s] = (i == j ? 1. : 0.) - X[i][j][s];
  for (int i = 0; i < N; ++i)
    for (int j = 0; j <= i; ++j)
    {
      double a[S] = {};
      for (int k = 0; k < N; ++k)
        for (int s = 0; s < S; ++s)
          a[s] += X[k][i][s] * X[k][j][s];
      for (int s = 0; s < S; ++s)
        A[i][j][ETE * S + s] = a[s];
    }
}

/// The Householder steps of tridiagonalize from column K on (K a constant, so that every loop has a
/// fixed trip count and unrolls): d(K), e(K), and each matrix's trailing block reduced. A matrix
/// already tridiagonal in column K gets beta = 0, v = 0 (H = I): its update subtracts zeros. Every
/// matrix's step is computed branch-free (selects), so that the loop over the matrices runs in lanes.
template<int N, int M, int K>
void householderSteps(double (&A)[N][N][M], Tridiagonals<N, M> & T)
{
  if constexpr (K < N - 2)
  {
    double v[N][M], p[N][M], beta[M], c[M], tail[M] = {}; // tail: ||A(K+2:, K)||^2
    for (int i = K + 2; i < N; ++i)
      for (int m = 0; m < M; ++m)
        tail[m] += A[i][K][m] * A[i][K][m];
    for (int m = 0; m < M; ++m)
    {
      T.d[K][m] = A[K][K][m];
      const double x0 = A[K + 1][K][m], norm = std::sqrt(x0 * x0 + tail[m]);
      const double alpha = x0 > 0. ? -norm : norm; // H = I - beta v v^T maps A(K+1:, K) to alpha e_1
      const double inv = 1. / (alpha * (alpha - x0)); // 2 / v^T v
      const bool reduce = tail[m] != 0.;
      beta[m] = reduce ? inv : 0.;
      v[K + 1][m] = reduce ? x0 - alpha : 0.;
      T.e[K][m] = reduce ? alpha : x0;
      c[m] = 0.;
    }
    for (int i = K + 2; i < N; ++i)
      for (int m = 0; m < M; ++m)
        v[i][m] = tail[m] != 0. ? A[i][K][m] : 0.;
    for (int i = K + 1; i < N; ++i) // p = beta A v, then w = p - (beta / 2)(v^T p) v
    {
      double s[M] = {};
      for (int j = K + 1; j <= i; ++j)
        for (int m = 0; m < M; ++m)
          s[m] += A[i][j][m] * v[j][m];
      for (int j = i + 1; j < N; ++j)
        for (int m = 0; m < M; ++m)
          s[m] += A[j][i][m] * v[j][m];
      for (int m = 0; m < M; ++m)
      {
        p[i][m] = beta[m] * s[m];
        c[m] += v[i][m] * p[i][m];
      }
    }
    for (int m = 0; m < M; ++m)
      c[m] *= 0.5 * beta[m];
    for (int i = K + 1; i < N; ++i)
      for (int m = 0; m < M; ++m)
        p[i][m] -= c[m] * v[i][m];
    for (int i = K + 1; i < N; ++i) // A <- H A H = A - v w^T - w v^T on the trailing block (lower triangle)
      for (int j = K + 1; j <= i; ++j)
        for (int m = 0; m < M; ++m)
          A[i][j][m] -= v[i][m] * p[j][m] + p[i][m] * v[j][m];
    householderSteps<N, M, K + 1>(A, T);
  }
}

/// Householder reductions of M symmetric matrices to tridiagonal form Q^T A Q = T, in place in A
/// (their lower triangles, A[i][j][m] = A_m(i, j) for j <= i, the matrix index innermost). Plain
/// loops of fixed trip counts, which unroll (Eigen's blocked reduction costs more than its
/// ~4 N^3 / 3 flops at N = 6, 7), the M reductions step by step together, each step's products
/// across the matrices in SIMD lanes. Backward stable: eig(T) = eig(A + dA), ||dA|| <= c eps ||A||
/// (Golub, Van Loan, Matrix Computations, 4th ed., 8.3.1).
template<int N, int M>
void tridiagonalize(double (&A)[N][N][M], Tridiagonals<N, M> & T)
{
  householderSteps<N, M, 0>(A, T);
  for (int m = 0; m < M; ++m)
  {
    T.d[N - 2][m] = A[N - 2][N - 2][m];
    T.d[N - 1][m] = A[N - 1][N - 1][m];
    T.e[N - 2][m] = A[N - 1][N - 2][m];
    T.e[N - 1][m] = 0.;
  }
}

/// The extreme eigenvalues `wanted` of the symmetric tridiagonal matrices T (tridiagonalize) into x,
/// by Laguerre's iteration on p(y) = det(y I - T / s) from the Gershgorin bound, or the wanted one
/// where it is tighter (Wanted::bound; s the Gershgorin scale of the matrix, so that p and its
/// derivatives stay far inside the range of a double for N <= 7): for a polynomial with real roots
/// it converges monotonically (cubically for a simple root) from outside the spectrum to the extreme
/// root. p, p' and p'' come from the leading minors' recurrence
/// u_k = (y - d_k) u_(k-1) - e_(k-1)^2 u_(k-2) and its derivatives (the Sturm sequence, no division),
/// then S1 = p'/p = sum 1/(y - lambda_i) and S2 = S1^2 - p''/p = sum 1/(y - lambda_i)^2. A run stops
/// when sqrt(N / S2), which bounds the distance from y to the nearest eigenvalue (here the extreme
/// one), is below tol = 2 eps, where p(y) = 0 (y is the eigenvalue), where the iterate no longer
/// moves outwards-in (round-off level), or, after a step below BRACKET_STEP, where the sign of p at
/// tol beyond the new iterate puts the eigenvalue within tol of it (one pass of the recurrence
/// instead of another iteration): the result is within c eps ||T|| of eig(T).
///
/// The runs still iterating are stored by position (d[k][p]) and advance together: the recurrences,
/// the Laguerre steps and the sign tests run across the positions in SIMD lanes, branch-free; a run
/// that stops hands its position to the last one. Of two rival runs (Wanted::rival) one stops
/// without its eigenvalue once its iterate, a bound on it, shows that its side does not reach beyond
/// the other's: at the start from the diagonal, a bound on the rival's eigenvalue, or when the rival
/// has found its own.
template<int N, int M, int K>
void extremeEigenvalues(const Tridiagonals<N, K> & T, const Wanted (&wanted)[M], double (&x)[M])
{
  constexpr double tol = 2. * std::numeric_limits<double>::epsilon();
  double lo[K], hi[K]; // per matrix: Gershgorin's interval
  for (int m = 0; m < K; ++m)
  {
    lo[m] = hi[m] = T.d[0][m];
    for (int k = 0; k < N; ++k)
    {
      const double r = std::abs(T.e[k][m]) + (k > 0 ? std::abs(T.e[k - 1][m]) : 0.);
      lo[m] = std::min(lo[m], T.d[k][m] - r);
      hi[m] = std::max(hi[m], T.d[k][m] + r);
    }
  }
  const auto diagonal = [&T](int m, bool largest) // the diagonal's largest or smallest entry of matrix m
  {
    double x = T.d[0][m];
    for (int k = 0; k < N; ++k)
      x = largest ? std::max(x, T.d[k][m]) : std::min(x, T.d[k][m]);
    return x;
  };
  double d[N][M], e2[N][M], y[M], scale[M], dir[M], outside[M];
  double beaten[M]; // by wanted index: what the rival's side reaches at least (-inf: no rival)
  int slot[M], na = 0; // the runs still iterating: positions 0 .. na-1, slot[p] their index in wanted
  for (int s = 0; s < M; ++s)
  {
    const int m = wanted[s].matrix;
    // the rival's eigenvalue lies beyond the diagonal's extreme on its side (d(k) = e_k^T T e_k)
    beaten[s] = wanted[s].rival < 0 ? -std::numeric_limits<double>::infinity()
                                    : wanted[wanted[s].rival].reach(diagonal(m, !wanted[s].largest));
    const double sc = std::max(std::abs(lo[m]), std::abs(hi[m]));
    if (!(sc > 0.)) // the zero matrix, or one with a NaN
    {
      x[s] = sc == 0. ? 0. : std::numeric_limits<double>::quiet_NaN();
      continue;
    }
    double start = wanted[s].largest ? hi[m] : lo[m];
    if (!std::isnan(wanted[s].bound))
      start = wanted[s].largest ? std::min(start, wanted[s].bound) : std::max(start, wanted[s].bound);
    if (wanted[s].reach(start) <= beaten[s]) // this side cannot win: no run
    {
      x[s] = start;
      continue;
    }
    const int p = na++;
    const double inv = 1. / sc;
    for (int k = 0; k < N; ++k)
    {
      d[k][p] = T.d[k][m] * inv;
      e2[k][p] = T.e[k][m] * inv * (T.e[k][m] * inv);
    }
    y[p] = start * inv;
    scale[p] = sc;
    dir[p] = wanted[s].largest ? -1. : 1.; // from y towards the spectrum
    // the sign of p(y) outside the spectrum on this side: + above it, (-1)^N below
    outside[p] = wanted[s].largest || N % 2 == 0 ? 1. : -1.;
    slot[p] = s;
  }
  for (int it = 0; it < 64 && na > 0; ++it)
  {
    double u[M], u1[M], du[M], du1[M], ddu[M], ddu1[M]; // u_k, u_(k-1) and their derivatives
    for (int p = 0; p < na; ++p)
    {
      u1[p] = 1.;
      u[p] = y[p] - d[0][p];
      du1[p] = 0.;
      du[p] = 1.;
      ddu1[p] = 0.;
      ddu[p] = 0.;
    }
    for (int k = 1; k < N; ++k)
      for (int p = 0; p < na; ++p)
      {
        const double a = y[p] - d[k][p], b = e2[k - 1][p];
        const double nu = a * u[p] - b * u1[p];
        const double ndu = u[p] + a * du[p] - b * du1[p];
        const double nddu = 2. * du[p] + a * ddu[p] - b * ddu1[p];
        u1[p] = u[p];
        u[p] = nu;
        du1[p] = du[p];
        du[p] = ndu;
        ddu1[p] = ddu[p];
        ddu[p] = nddu;
      }
    double more[M]; // 1: the run goes on
    for (int p = 0; p < na; ++p) // one Laguerre step of every run, and its sign test, branch-free
    {
      const double ip = 1. / u[p], S1 = du[p] * ip, S2 = S1 * S1 - ddu[p] * ip;
      const double disc = std::sqrt(std::max((N - 1) * (N * S2 - S1 * S1), 0.));
      const double yn = y[p] - N / (S1 > 0. ? S1 + disc : S1 - disc);
      // p(y) = 0, or sqrt(N / S2) <= tol (within tol of the extreme eigenvalue), or no more monotone
      // progress (round-off level): the run has its eigenvalue at y
      const bool go = (u[p] != 0.) & (tol * tol * S2 < N) & ((yn - y[p]) * dir[p] > 0.);
      const bool small = go & (std::abs(yn - y[p]) < BRACKET_STEP);
      y[p] = go ? yn : y[p];
      // within tol already? p at tol beyond y, towards the spectrum, has the sign of p beyond it
      const double z = y[p] + dir[p] * tol;
      double v1 = 1., v = z - d[0][p];
      for (int k = 1; k < N; ++k)
      {
        const double nv = (z - d[k][p]) * v - e2[k - 1][p] * v1;
        v1 = v;
        v = nv;
      }
      more[p] = go & !(small & (v * outside[p] <= 0.)) ? 1. : 0.;
    }
    for (int p = na - 1; p >= 0; --p) // downwards: a finished run's place takes the last one, already done
    {
      const Wanted & w = wanted[slot[p]];
      const bool lost = more[p] != 0. && w.reach(y[p] * scale[p]) <= beaten[slot[p]]; // y bounds this side's reach
      if (more[p] != 0. && !lost)
        continue;
      x[slot[p]] = y[p] * scale[p];
      if (!lost && w.rival >= 0) // found: the rival's side must reach beyond it to win
        beaten[w.rival] = std::max(beaten[w.rival], w.reach(x[slot[p]]));
      const int q = --na;
      for (int k = 0; k < N; ++k)
      {
        d[k][p] = d[k][q];
        e2[k][p] = e2[k][q];
      }
      y[p] = y[q];
      scale[p] = scale[q];
      dir[p] = dir[q];
      outside[p] = outside[q];
      slot[p] = slot[q];
    }
  }
  for (int p = 0; p < na; ++p) // runs that reached 64 iterations
    x[slot[p]] = y[p] * scale[p];
}

/// Lemma 3's terms of every lane of b into r (robust/model_errors.py error_terms), or without
/// `eigenvalues` those of Gamma and Gamma_hat alone (PHI, INV_PHI, INV_PHI_WEIGHTED; the others
/// untouched); b.spd[s] false where lane s's Lambda is not positive definite (its terms unread).
/// With Lambda = L L^T and W = L^-1: the 2-norms and eigenvalues of Lemma3Term as extreme
/// eigenvalues of the Symmetric matrices, each to c eps times the matrix's norm.
template<int N, int S>
void blockTerms(Block<N, S> & b, bool eigenvalues, double (&r)[LEMMA3_TERM_COUNT][S])
{
  double F[N][N][S], W[N][N][S];
  blockCholesky(b, F);
  blockLowerInverse(F, W);
  blockGammaTerms(b, W, r);
  if (!eigenvalues)
    return;
  double A[N][N][SYMMETRIC_COUNT * S];
  blockSymmetric(b, W, A);
  Tridiagonals<N, SYMMETRIC_COUNT * S> T;
  tridiagonalize(A, T);
  constexpr int RUNS = 9;
  Wanted wanted[RUNS * S];
  for (int s = 0; s < S; ++s)
  {
    // lambda_min(Lambda) >= 1 / trace(Lambda^-1) = 1 / ||W||_F^2, less 1e-6 of it for the round-off of W
    // (c eps cond(Lambda) relative): a start from below within a factor N, where Gershgorin's is far below
    double fro = 0.;
    for (int i = 0; i < N; ++i)
      for (int j = 0; j <= i; ++j)
        fro += W[i][j][s] * W[i][j][s];
    const auto at = [s](int k) { return k * S + s; };
    const double none = std::numeric_limits<double>::quiet_NaN();
    // alpha_radius and inertia_error are max |lambda - c| over eig(L^-1 Lambda_hat L^-T) (c = 1) and
    // eig(Lambda_hat - Lambda) (c = 0): rival runs, only the winning side found
    const Wanted runs[RUNS] = {{at(LAMBDA), false, (1. - 1e-6) / fro}, {at(LAMBDA), true},
                               {at(CONGRUENT), false, none, at(3), 1.}, {at(CONGRUENT), true, none, at(2), 1.},
                               {at(ETE), true}, {at(SYM), false}, {at(ESTIMATE), true},
                               {at(DIFFERENCE), false, none, at(8), 0.}, {at(DIFFERENCE), true, none, at(7), 0.}};
    for (int k = 0; k < RUNS; ++k)
      wanted[at(k)] = runs[k];
  }
  double x[RUNS * S];
  extremeEigenvalues(T, wanted, x);
  for (int s = 0; s < S; ++s)
  {
    const auto X = [&](int k) { return x[k * S + s]; };
    const auto reach = [&](int k) { return wanted[k * S + s].reach(x[k * S + s]); };
    r[ALPHA_RADIUS][s] = std::max(reach(2), reach(3)); // max |1 - lambda|
    r[ALPHA][s] = std::sqrt(std::max(X(4), 0.));
    r[SYM_DEFICIT][s] = -X(5);
    r[ESTIMATE_NORM][s] = X(6);
    r[INERTIA_ERROR][s] = std::max(reach(7), reach(8)); // max |lambda|
    r[INV_INERTIA_NORM][s] = 1. / X(0);
    r[INERTIA_NORM][s] = X(1);
    r[COND][s] = X(1) / X(0);
  }
}

/// This copy's entry points, for lemma3.cpp's onCopy.
struct Copy
{
  template<int N, int S>
  static void velocities(const Chain<N> & chain, KinematicsBlock<N, S> & k)
  {
    blockVelocities(chain, k);
  }

  template<int N, int S>
  static void passes(const Chain<N> & chain, int payload, const Parameters & dP, const double (&t)[S],
                     const KinematicsBlock<N, S> & k, double (*L)[N][N][S], double (&G)[N][S])
  {
    blockPasses(chain, payload, dP, t, k, L, G);
  }

  template<int N, int S>
  static void terms(Block<N, S> & b, bool eigenvalues, double (&r)[LEMMA3_TERM_COUNT][S])
  {
    blockTerms(b, eigenvalues, r);
  }
};
