// Tests of the raw NCHW convolution kernels (compute/nn/kernels/conv.h) against naive
// double-precision references.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "nn/kernels/conv.h"

namespace laof::nn::kernels {
namespace {

using Vec = std::vector<float>;
using DVec = std::vector<double>;

long xsize(const Conv2dGeom& g) {
  return static_cast<long>(g.n) * g.c_in * g.h * g.w;
}
long wsize(const Conv2dGeom& g) {
  return static_cast<long>(g.c_out) * g.c_in * g.k * g.k;
}
long ysize(const Conv2dGeom& g) {
  return static_cast<long>(g.n) * g.c_out * g.out_h() * g.out_w();
}

Vec random_vec(long n, std::mt19937& rng, float lo = -1.0f, float hi = 1.0f) {
  std::uniform_real_distribution<float> d(lo, hi);
  Vec v(static_cast<std::size_t>(n));
  for (float& f : v) f = d(rng);
  return v;
}

template <class T>
std::vector<T> absv(const std::vector<T>& v) {
  std::vector<T> r(v.size());
  for (std::size_t i = 0; i < v.size(); ++i) r[i] = std::abs(v[i]);
  return r;
}

DVec to_d(const Vec& v) {
  return DVec(v.begin(), v.end());
}

// ----- naive references (double accumulation) ------------------------------------------------

// Calls f(output index, input index, weight index) for every (output pixel, tap) whose input
// pixel lies inside the image (taps on the zero padding contribute nothing).
template <class F>
void for_each_tap(const Conv2dGeom& g, F f) {
  const int OH = g.out_h(), OW = g.out_w();
  for (int n = 0; n < g.n; ++n) {
    for (int o = 0; o < g.c_out; ++o) {
      for (int c = 0; c < g.c_in; ++c) {
        for (int u = 0; u < g.k; ++u) {
          for (int v = 0; v < g.k; ++v) {
            const long wi = ((static_cast<long>(o) * g.c_in + c) * g.k + u) * g.k + v;
            for (int i = 0; i < OH; ++i) {
              const int si = i * g.stride + u - g.pad;
              if (si < 0 || si >= g.h) continue;
              const long yrow = ((static_cast<long>(n) * g.c_out + o) * OH + i) * OW;
              const long xrow = ((static_cast<long>(n) * g.c_in + c) * g.h + si) * g.w;
              // Valid j: 0 <= j*stride + v - pad < w.
              int jlo = 0;
              while (jlo < OW && jlo * g.stride + v - g.pad < 0) ++jlo;
              int jhi = OW;
              while (jhi > jlo && (jhi - 1) * g.stride + v - g.pad >= g.w) --jhi;
              const long xoff = xrow + v - g.pad;
              for (int j = jlo; j < jhi; ++j)
                f(yrow + j, xoff + static_cast<long>(j) * g.stride, wi);
            }
          }
        }
      }
    }
  }
}

DVec ref_forward(const Conv2dGeom& g, const DVec& x, const DVec& w, const DVec* b) {
  DVec y(static_cast<std::size_t>(ysize(g)), 0.0);
  for_each_tap(g, [&](long yi, long xi, long wi) { y[yi] += w[wi] * x[xi]; });
  if (b != nullptr) {
    const long P = static_cast<long>(g.out_h()) * g.out_w();
    for (long i = 0; i < ysize(g); ++i) y[i] += (*b)[(i / P) % g.c_out];
  }
  return y;
}

// y + b broadcast over n and pixels.
DVec with_bias(const Conv2dGeom& g, DVec y, const DVec& b) {
  const long P = static_cast<long>(g.out_h()) * g.out_w();
  for (long i = 0; i < ysize(g); ++i) y[i] += b[(i / P) % g.c_out];
  return y;
}

struct DGrads {
  DVec dx, dw, db;
};

DGrads ref_backward(const Conv2dGeom& g, const DVec& x, const DVec& w, const DVec& dy) {
  DGrads r;
  r.dx.assign(static_cast<std::size_t>(xsize(g)), 0.0);
  r.dw.assign(static_cast<std::size_t>(wsize(g)), 0.0);
  r.db.assign(static_cast<std::size_t>(g.c_out), 0.0);
  for_each_tap(g, [&](long yi, long xi, long wi) {
    r.dx[xi] += w[wi] * dy[yi];
    r.dw[wi] += x[xi] * dy[yi];
  });
  const long P = static_cast<long>(g.out_h()) * g.out_w();
  for (long i = 0; i < ysize(g); ++i) r.db[(i / P) % g.c_out] += dy[i];
  return r;
}

// |got - (base + ref)| <= rtol * (|base| + mag) + atol, where mag is the reference evaluated on
// absolute values (the sum of the magnitudes of all terms).
::testing::AssertionResult near_all(const Vec& got, const DVec& ref, const DVec& mag,
                                    const Vec* base = nullptr, double rtol = 3e-6) {
  if (got.size() != ref.size()) return ::testing::AssertionFailure() << "size mismatch";
  for (std::size_t i = 0; i < got.size(); ++i) {
    const double b = base != nullptr ? (*base)[i] : 0.0;
    const double want = b + ref[i];
    const double tol = rtol * (std::abs(b) + mag[i]) + 1e-7;
    if (!(std::abs(got[i] - want) <= tol)) {
      return ::testing::AssertionFailure()
             << "index " << i << ": got " << got[i] << " want " << want << " tol " << tol;
    }
  }
  return ::testing::AssertionSuccess();
}

std::string geom_str(const Conv2dGeom& g) {
  char buf[128];
  std::snprintf(buf, sizeof buf, "n%d c%d->%d %dx%d k%d s%d p%d", g.n, g.c_in, g.c_out, g.h, g.w,
                g.k, g.stride, g.pad);
  return buf;
}

// Full check of forward and (accumulating) backward against the reference.
void check_conv(const Conv2dGeom& g, std::mt19937& rng, double rtol = 3e-6) {
  SCOPED_TRACE(geom_str(g));
  const Vec x = random_vec(xsize(g), rng), w = random_vec(wsize(g), rng);
  const Vec b = random_vec(g.c_out, rng), dy = random_vec(ysize(g), rng);
  const DVec xd = to_d(x), wd = to_d(w), bd = to_d(b), dyd = to_d(dy);
  const DVec xa = absv(xd), wa = absv(wd), ba = absv(bd), dya = absv(dyd);

  Vec y(static_cast<std::size_t>(ysize(g)), 123.0f);
  conv2d_forward(g, x.data(), w.data(), b.data(), y.data());
  const DVec yr = ref_forward(g, xd, wd, nullptr), ya = ref_forward(g, xa, wa, nullptr);
  EXPECT_TRUE(near_all(y, with_bias(g, yr, bd), with_bias(g, ya, ba), nullptr, rtol));
  Vec y0(y.size(), -7.0f);
  conv2d_forward(g, x.data(), w.data(), nullptr, y0.data());
  EXPECT_TRUE(near_all(y0, yr, ya, nullptr, rtol));

  // Backward accumulates into pre-filled gradients.
  const Vec dx0 = random_vec(xsize(g), rng), dw0 = random_vec(wsize(g), rng);
  const Vec db0 = random_vec(g.c_out, rng);
  Vec dx = dx0, dw = dw0, db = db0;
  conv2d_backward(g, x.data(), w.data(), dy.data(), dx.data(), dw.data(), db.data());
  const DGrads r = ref_backward(g, xd, wd, dyd);
  const DGrads ra = ref_backward(g, xa, wa, dya);
  EXPECT_TRUE(near_all(dx, r.dx, ra.dx, &dx0, rtol)) << "dx";
  EXPECT_TRUE(near_all(dw, r.dw, ra.dw, &dw0, rtol)) << "dw";
  EXPECT_TRUE(near_all(db, r.db, ra.db, &db0, rtol)) << "db";
}

Conv2dGeom random_geom(std::mt19937& rng) {
  auto uni = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
  Conv2dGeom g{};
  g.k = uni(1, 3);
  g.stride = uni(1, 2);
  g.pad = uni(0, 1);
  g.n = uni(1, 3);
  g.c_in = uni(1, 20);
  g.c_out = uni(1, 20);
  // Mix narrow images (GEMM path) and rows >= 16 wide (direct path, with ragged vectors).
  g.w = uni(0, 1) ? uni(1, 15) : uni(16, 40);
  g.h = uni(1, 18);
  g.w = std::max(g.w, g.k - 2 * g.pad);
  g.h = std::max(g.h, g.k - 2 * g.pad);
  return g;
}

TEST(ConvKernels, RandomGeometriesMatchNaive) {
  std::mt19937 rng(1234);
  for (int it = 0; it < 160; ++it) check_conv(random_geom(rng), rng);
}

TEST(ConvKernels, EdgeGeometries) {
  std::mt19937 rng(99);
  // 1x1 (flat path, aligned and ragged pixel counts), pad > k-1, tiny images, wide rows.
  const Conv2dGeom gs[] = {
      {2, 5, 8, 8, 7, 1, 1, 0},
      {2, 5, 9, 7, 7, 1, 1, 0},
      {1, 3, 16, 16, 4, 1, 1, 1},
      {2, 3, 5, 5, 2, 3, 1, 2},
      {1, 2, 1, 1, 3, 3, 1, 1},
      {1, 4, 2, 2, 5, 2, 2, 0},
      {1, 3, 4, 70, 13, 3, 1, 1},
      {3, 2, 6, 33, 25, 3, 1, 0},
      {1, 1, 3, 16, 1, 2, 1, 1},
      {2, 17, 5, 48, 11, 3, 2, 1},
      {1, 6, 3, 31, 9, 3, 1, 2},
      // im2col panels over several batches with a smaller last one (16-aligned and ragged
      // pixel counts), and a weight gradient with 5 lane vectors (split 3 + 2).
      {4, 64, 8, 8, 16, 3, 1, 1},
      {7, 256, 10, 10, 8, 3, 2, 1},
      {2, 16, 16, 16, 80, 3, 1, 1},
  };
  for (const Conv2dGeom& g : gs) check_conv(g, rng);
}

TEST(ConvKernels, RealShapesMatchNaive) {
  std::mt19937 rng(7);
  const Conv2dGeom gs[] = {
      {1, 6, 64, 64, 64, 3, 1, 1},  {1, 64, 32, 32, 64, 3, 1, 1}, {1, 128, 16, 16, 128, 3, 1, 1},
      {2, 128, 8, 8, 128, 3, 1, 1}, {1, 24, 64, 64, 12, 3, 1, 1}, {1, 12, 64, 64, 24, 3, 1, 1},
      {2, 8, 64, 64, 4, 3, 1, 1},   {2, 48, 32, 32, 24, 3, 1, 1}, {2, 24, 64, 64, 48, 2, 2, 0},
      {2, 384, 2, 2, 768, 2, 2, 0}, {3, 64, 8, 8, 32, 1, 1, 0},   {1, 27, 64, 64, 24, 3, 1, 1},
  };
  for (const Conv2dGeom& g : gs) check_conv(g, rng, 4e-6);
}

TEST(ConvKernels, NullGradientsAreSkipped) {
  std::mt19937 rng(5);
  const Conv2dGeom gs[] = {{2, 5, 20, 20, 6, 3, 1, 1}, {2, 5, 9, 9, 6, 3, 2, 1}};
  for (const Conv2dGeom& g : gs) {
    SCOPED_TRACE(geom_str(g));
    const Vec x = random_vec(xsize(g), rng), w = random_vec(wsize(g), rng);
    const Vec dy = random_vec(ysize(g), rng);
    Vec dx(static_cast<std::size_t>(xsize(g)), 0.5f), dw(static_cast<std::size_t>(wsize(g)), 0.5f);
    Vec db(static_cast<std::size_t>(g.c_out), 0.5f);
    conv2d_backward(g, x.data(), w.data(), dy.data(), dx.data(), dw.data(), db.data());
    // Each gradient alone, with the unused inputs passed as null.
    Vec dx1(dx.size(), 0.5f), dw1(dw.size(), 0.5f), db1(db.size(), 0.5f);
    conv2d_backward(g, nullptr, w.data(), dy.data(), dx1.data(), nullptr, nullptr);
    conv2d_backward(g, x.data(), nullptr, dy.data(), nullptr, dw1.data(), nullptr);
    conv2d_backward(g, nullptr, nullptr, dy.data(), nullptr, nullptr, db1.data());
    conv2d_backward(g, nullptr, nullptr, dy.data(), nullptr, nullptr, nullptr);
    EXPECT_EQ(dx, dx1);
    EXPECT_EQ(dw, dw1);
    EXPECT_EQ(db, db1);
  }
}

// Bitwise reproducibility: repeated calls, and a call from another thread.
TEST(ConvKernels, Deterministic) {
  std::mt19937 rng(11);
  const Conv2dGeom gs[] = {
      {3, 16, 32, 32, 24, 3, 1, 1}, {4, 32, 8, 8, 32, 3, 1, 1}, {2, 8, 17, 17, 6, 3, 2, 1}};
  for (const Conv2dGeom& g : gs) {
    const Vec x = random_vec(xsize(g), rng), w = random_vec(wsize(g), rng);
    const Vec b = random_vec(g.c_out, rng), dy = random_vec(ysize(g), rng);
    auto run = [&](Vec& y, Vec& dx, Vec& dw, Vec& db) {
      y.assign(static_cast<std::size_t>(ysize(g)), 0.0f);
      dx.assign(static_cast<std::size_t>(xsize(g)), 0.0f);
      dw.assign(static_cast<std::size_t>(wsize(g)), 0.0f);
      db.assign(static_cast<std::size_t>(g.c_out), 0.0f);
      conv2d_forward(g, x.data(), w.data(), b.data(), y.data());
      conv2d_backward(g, x.data(), w.data(), dy.data(), dx.data(), dw.data(), db.data());
    };
    Vec y1, dx1, dw1, db1, y2, dx2, dw2, db2, y3, dx3, dw3, db3;
    run(y1, dx1, dw1, db1);
    run(y2, dx2, dw2, db2);
    std::thread t([&] { run(y3, dx3, dw3, db3); });
    t.join();
    for (const Vec* v : {&y2, &y3}) {
      EXPECT_EQ(0, std::memcmp(y1.data(), v->data(), y1.size() * sizeof(float)));
    }
    for (const Vec* v : {&dx2, &dx3}) {
      EXPECT_EQ(0, std::memcmp(dx1.data(), v->data(), dx1.size() * sizeof(float)));
    }
    for (const Vec* v : {&dw2, &dw3}) {
      EXPECT_EQ(0, std::memcmp(dw1.data(), v->data(), dw1.size() * sizeof(float)));
    }
    for (const Vec* v : {&db2, &db3}) {
      EXPECT_EQ(0, std::memcmp(db1.data(), v->data(), db1.size() * sizeof(float)));
    }
  }
}

// Two threads running different kernels at the same time on their own buffers (per-thread
// scratch, no shared mutable state): each result equals the single-threaded one bitwise.
TEST(ConvKernels, ConcurrentCallsMatchSequential) {
  std::mt19937 rng(13);
  const Conv2dGeom ga{3, 8, 24, 24, 12, 3, 1, 1}, gb{4, 16, 8, 8, 24, 3, 1, 1};
  struct Job {
    Conv2dGeom g;
    Vec x, w, dy;
  };
  Job jobs[2] = {
      {ga, random_vec(xsize(ga), rng), random_vec(wsize(ga), rng), random_vec(ysize(ga), rng)},
      {gb, random_vec(xsize(gb), rng), random_vec(wsize(gb), rng), random_vec(ysize(gb), rng)}};
  auto run = [](const Job& j, int reps) {
    Vec out;
    for (int r = 0; r < reps; ++r) {
      Vec y(static_cast<std::size_t>(ysize(j.g))), dx(static_cast<std::size_t>(xsize(j.g)), 0.0f);
      Vec dw(static_cast<std::size_t>(wsize(j.g)), 0.0f);
      conv2d_forward(j.g, j.x.data(), j.w.data(), nullptr, y.data());
      conv2d_backward(j.g, j.x.data(), j.w.data(), j.dy.data(), dx.data(), dw.data(), nullptr);
      out = y;
      out.insert(out.end(), dx.begin(), dx.end());
      out.insert(out.end(), dw.begin(), dw.end());
    }
    return out;
  };
  const Vec ref0 = run(jobs[0], 1), ref1 = run(jobs[1], 1);
  Vec got0, got1;
  std::thread t0([&] { got0 = run(jobs[0], 20); });
  std::thread t1([&] { got1 = run(jobs[1], 20); });
  t0.join();
  t1.join();
  ASSERT_EQ(ref0.size(), got0.size());
  ASSERT_EQ(ref1.size(), got1.size());
  EXPECT_EQ(0, std::memcmp(ref0.data(), got0.data(), ref0.size() * sizeof(float)));
  EXPECT_EQ(0, std::memcmp(ref1.data(), got1.data(), ref1.size() * sizeof(float)));
}

// Ties the reference itself to the math: central differences of L = sum(r * conv(x, w, b)).
TEST(ConvKernels, ReferenceGradientsMatchFiniteDifferences) {
  std::mt19937 rng(3);
  const Conv2dGeom gs[] = {
      {2, 3, 5, 6, 2, 3, 1, 1}, {1, 2, 7, 7, 3, 3, 2, 1}, {1, 2, 4, 4, 2, 2, 2, 0}};
  for (const Conv2dGeom& g : gs) {
    SCOPED_TRACE(geom_str(g));
    DVec x = to_d(random_vec(xsize(g), rng)), w = to_d(random_vec(wsize(g), rng));
    DVec b = to_d(random_vec(g.c_out, rng));
    const DVec r = to_d(random_vec(ysize(g), rng));
    auto loss = [&] {
      const DVec y = ref_forward(g, x, w, &b);
      double s = 0.0;
      for (std::size_t i = 0; i < y.size(); ++i) s += r[i] * y[i];
      return s;
    };
    const DGrads gr = ref_backward(g, x, w, r);
    const double eps = 1e-4;
    auto fd = [&](DVec& p, std::size_t i) {
      const double keep = p[i];
      p[i] = keep + eps;
      const double lp = loss();
      p[i] = keep - eps;
      const double lm = loss();
      p[i] = keep;
      return (lp - lm) / (2 * eps);
    };
    for (std::size_t i = 0; i < x.size(); ++i) EXPECT_NEAR(fd(x, i), gr.dx[i], 1e-6);
    for (std::size_t i = 0; i < w.size(); ++i) EXPECT_NEAR(fd(w, i), gr.dw[i], 1e-6);
    for (std::size_t i = 0; i < b.size(); ++i) EXPECT_NEAR(fd(b, i), gr.db[i], 1e-6);
  }
}

// ----- ConvTranspose2x2 -----------------------------------------------------------------------

struct TGeom {
  int n, c_in, h, w, c_out;
};

// y[n,o,2i+a,2j+b] = bias[o] + sum_c x[n,c,i,j] * wt[c,o,a,b], and its gradients for dy.
void ref_transpose(const TGeom& t, const DVec& x, const DVec& wt, const DVec* b, const DVec& dy,
                   DVec& y, DVec& dx, DVec& dw, DVec& db) {
  const int H = 2 * t.h, W = 2 * t.w;
  y.assign(static_cast<std::size_t>(t.n) * t.c_out * H * W, 0.0);
  dx.assign(static_cast<std::size_t>(t.n) * t.c_in * t.h * t.w, 0.0);
  dw.assign(static_cast<std::size_t>(t.c_in) * t.c_out * 4, 0.0);
  db.assign(static_cast<std::size_t>(t.c_out), 0.0);
  for (int n = 0; n < t.n; ++n) {
    for (int o = 0; o < t.c_out; ++o) {
      for (int p = 0; p < H; ++p) {
        for (int q = 0; q < W; ++q) {
          const long yi = ((static_cast<long>(n) * t.c_out + o) * H + p) * W + q;
          const int i = p / 2, a = p % 2, j = q / 2, bb = q % 2;
          if (b != nullptr) y[yi] += (*b)[o];
          db[o] += dy[yi];
          for (int c = 0; c < t.c_in; ++c) {
            const long xi = ((static_cast<long>(n) * t.c_in + c) * t.h + i) * t.w + j;
            const long wi = ((static_cast<long>(c) * t.c_out + o) * 2 + a) * 2 + bb;
            y[yi] += x[xi] * wt[wi];
            dx[xi] += wt[wi] * dy[yi];
            dw[wi] += x[xi] * dy[yi];
          }
        }
      }
    }
  }
}

TEST(ConvTranspose2x2, MatchesNaive) {
  std::mt19937 rng(21);
  // Eigen path (h*w % 16 != 0) and register-tile path (single / multiple / ragged batches).
  std::vector<TGeom> gs = {{2, 3, 5, 7, 4},     {1, 1, 1, 1, 1},   {3, 16, 8, 8, 8},
                           {2, 48, 16, 16, 24}, {4, 96, 2, 2, 48}, {1, 24, 32, 32, 12},
                           {10, 8, 8, 8, 4},    {3, 20, 4, 4, 40}, {2, 5, 8, 2, 3}};
  for (int it = 0; it < 20; ++it) {
    auto uni = [&](int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng); };
    gs.push_back({uni(1, 3), uni(1, 12), uni(1, 9), uni(1, 9), uni(1, 12)});
  }
  for (const TGeom& t : gs) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "n%d %d->%d @%dx%d", t.n, t.c_in, t.c_out, t.h, t.w);
    SCOPED_TRACE(buf);
    const long xs = static_cast<long>(t.n) * t.c_in * t.h * t.w;
    const long ws = static_cast<long>(t.c_in) * t.c_out * 4;
    const long ys = static_cast<long>(t.n) * t.c_out * 4 * t.h * t.w;
    const Vec x = random_vec(xs, rng), wt = random_vec(ws, rng), b = random_vec(t.c_out, rng);
    const Vec dy = random_vec(ys, rng);
    DVec y, dx, dw, db, ya, dxa, dwa, dba;
    const DVec bd = to_d(b), ba = absv(bd);
    ref_transpose(t, to_d(x), to_d(wt), &bd, to_d(dy), y, dx, dw, db);
    ref_transpose(t, absv(to_d(x)), absv(to_d(wt)), &ba, absv(to_d(dy)), ya, dxa, dwa, dba);
    Vec yf(static_cast<std::size_t>(ys), 9.0f);
    conv_transpose2x2_forward(t.n, t.c_in, t.h, t.w, t.c_out, x.data(), wt.data(), b.data(),
                              yf.data());
    EXPECT_TRUE(near_all(yf, y, ya));
    const Vec dx0 = random_vec(xs, rng), dw0 = random_vec(ws, rng), db0 = random_vec(t.c_out, rng);
    Vec dxf = dx0, dwf = dw0, dbf = db0;
    conv_transpose2x2_backward(t.n, t.c_in, t.h, t.w, t.c_out, x.data(), wt.data(), dy.data(),
                               dxf.data(), dwf.data(), dbf.data());
    EXPECT_TRUE(near_all(dxf, dx, dxa, &dx0)) << "dx";
    EXPECT_TRUE(near_all(dwf, dw, dwa, &dw0)) << "dw";
    EXPECT_TRUE(near_all(dbf, db, dba, &db0)) << "db";
    // Nulls skipped; no bias.
    Vec dx1 = dx0;
    conv_transpose2x2_backward(t.n, t.c_in, t.h, t.w, t.c_out, nullptr, wt.data(), dy.data(),
                               dx1.data(), nullptr, nullptr);
    EXPECT_EQ(dx1, dxf);
    Vec y0(static_cast<std::size_t>(ys));
    conv_transpose2x2_forward(t.n, t.c_in, t.h, t.w, t.c_out, x.data(), wt.data(), nullptr,
                              y0.data());
    for (std::size_t i = 0; i < y0.size(); ++i) {
      const long o = (static_cast<long>(i) / (4L * t.h * t.w)) % t.c_out;
      ASSERT_NEAR(y0[i] + b[o], yf[i], 1e-5);
    }
  }
}

// ----- broadcast conv -------------------------------------------------------------------------

// Materialises concat(x_img, broadcast(z)) as an ordinary input tensor.
Vec concat_input(const Conv2dGeom& g, int c_img, const Vec& x_img, const Vec& z) {
  const int c_z = g.c_in - c_img;
  const long hw = static_cast<long>(g.h) * g.w;
  Vec x(static_cast<std::size_t>(xsize(g)));
  for (int n = 0; n < g.n; ++n) {
    for (int c = 0; c < g.c_in; ++c) {
      float* d = x.data() + (static_cast<long>(n) * g.c_in + c) * hw;
      for (long q = 0; q < hw; ++q) {
        d[q] = c < c_img ? x_img[(static_cast<long>(n) * c_img + c) * hw + q]
                         : z[static_cast<long>(n) * c_z + (c - c_img)];
      }
    }
  }
  return x;
}

// Dense-kernel stand-ins for ref_forward / ref_backward (float, fast) for shapes too large for
// the naive loops; the dense kernels themselves are checked against the naive reference above.
DVec dense_forward(const Conv2dGeom& g, const DVec& x, const DVec& w, const DVec& b) {
  const Vec xf(x.begin(), x.end()), wf(w.begin(), w.end()), bf(b.begin(), b.end());
  Vec y(static_cast<std::size_t>(ysize(g)));
  conv2d_forward(g, xf.data(), wf.data(), bf.data(), y.data());
  return to_d(y);
}
DGrads dense_backward(const Conv2dGeom& g, const DVec& x, const DVec& w, const DVec& dy) {
  const Vec xf(x.begin(), x.end()), wf(w.begin(), w.end()), dyf(dy.begin(), dy.end());
  Vec dx(static_cast<std::size_t>(xsize(g))), dw(static_cast<std::size_t>(wsize(g)));
  Vec db(static_cast<std::size_t>(g.c_out));
  conv2d_backward(g, xf.data(), wf.data(), dyf.data(), dx.data(), dw.data(), db.data());
  return DGrads{to_d(dx), to_d(dw), to_d(db)};
}

void check_broadcast(const Conv2dGeom& g, int c_img, std::mt19937& rng, bool naive = true) {
  SCOPED_TRACE(geom_str(g));
  SCOPED_TRACE(c_img);
  const int c_z = g.c_in - c_img;
  const long hw = static_cast<long>(g.h) * g.w;
  const Vec x_img = random_vec(static_cast<long>(g.n) * c_img * hw, rng);
  const Vec z = random_vec(static_cast<long>(g.n) * c_z, rng);
  const Vec w = random_vec(wsize(g), rng), b = random_vec(g.c_out, rng);
  const Vec dy = random_vec(ysize(g), rng);
  const Vec x = concat_input(g, c_img, x_img, z);
  const DVec xd = to_d(x), wd = to_d(w), bd = to_d(b), dyd = to_d(dy);
  const DVec xa = absv(xd), wa = absv(wd), ba = absv(bd), dya = absv(dyd);

  Vec y(static_cast<std::size_t>(ysize(g)), 5.0f);
  conv2d_broadcast_forward(g, c_img, c_img > 0 ? x_img.data() : nullptr, z.data(), w.data(),
                           b.data(), y.data());
  const double rtol = naive ? 3e-6 : 1e-5;
  const DVec r = naive ? ref_forward(g, xa, wa, &ba) : dense_forward(g, xa, wa, ba);
  EXPECT_TRUE(near_all(y, naive ? ref_forward(g, xd, wd, &bd) : dense_forward(g, xd, wd, bd), r,
                       nullptr, rtol));
  // Same as the dense kernel on the materialised concat (to float rounding).
  Vec yc(y.size());
  conv2d_forward(g, x.data(), w.data(), b.data(), yc.data());
  for (std::size_t i = 0; i < y.size(); ++i) ASSERT_NEAR(y[i], yc[i], 1e-5 * r[i] + 1e-6);

  const Vec dxi0 = random_vec(static_cast<long>(g.n) * c_img * hw, rng);
  const Vec dz0 = random_vec(static_cast<long>(g.n) * c_z, rng);
  const Vec dw0 = random_vec(wsize(g), rng), db0 = random_vec(g.c_out, rng);
  Vec dxi = dxi0, dz = dz0, dw = dw0, db = db0;
  conv2d_broadcast_backward(g, c_img, c_img > 0 ? x_img.data() : nullptr, z.data(), w.data(),
                            dy.data(), c_img > 0 ? dxi.data() : nullptr, dz.data(), dw.data(),
                            db.data());
  const DGrads gr = naive ? ref_backward(g, xd, wd, dyd) : dense_backward(g, xd, wd, dyd);
  const DGrads ga = naive ? ref_backward(g, xa, wa, dya) : dense_backward(g, xa, wa, dya);
  // dx of the concat splits into dx_img (image channels) and dz (sum over pixels).
  DVec rdxi(dxi.size()), adxi(dxi.size()), rdz(dz.size(), 0.0), adz(dz.size(), 0.0);
  for (int n = 0; n < g.n; ++n) {
    for (int c = 0; c < g.c_in; ++c) {
      for (long q = 0; q < hw; ++q) {
        const long src = (static_cast<long>(n) * g.c_in + c) * hw + q;
        if (c < c_img) {
          const long d = (static_cast<long>(n) * c_img + c) * hw + q;
          rdxi[d] = gr.dx[src];
          adxi[d] = ga.dx[src];
        } else {
          rdz[static_cast<long>(n) * c_z + c - c_img] += gr.dx[src];
          adz[static_cast<long>(n) * c_z + c - c_img] += ga.dx[src];
        }
      }
    }
  }
  EXPECT_TRUE(near_all(dxi, rdxi, adxi, &dxi0, rtol)) << "dx_img";
  EXPECT_TRUE(near_all(dz, rdz, adz, &dz0, rtol)) << "dz";
  EXPECT_TRUE(near_all(dw, gr.dw, ga.dw, &dw0, rtol)) << "dw";
  EXPECT_TRUE(near_all(db, gr.db, ga.db, &db0, rtol)) << "db";

  // Nulls skipped: dz alone.
  Vec dz1 = dz0;
  conv2d_broadcast_backward(g, c_img, nullptr, z.data(), w.data(), dy.data(), nullptr, dz1.data(),
                            nullptr, nullptr);
  EXPECT_EQ(dz1, dz);
}

TEST(ConvBroadcast, MatchesDenseConvOnConcat) {
  std::mt19937 rng(77);
  struct Case {
    Conv2dGeom g;
    int c_img;
    bool naive = true;
  };
  std::vector<Case> cases = {
      {{2, 3 + 16, 20, 20, 6, 3, 1, 1}, 3},
      {{2, 16, 20, 20, 6, 3, 1, 1}, 0},
      {{2, 5 + 4, 9, 11, 3, 1, 1, 0}, 5},
      {{1, 7, 6, 5, 4, 1, 1, 0}, 0},
      {{2, 2 + 3, 9, 8, 3, 3, 2, 1}, 2},
      {{1, 1 + 2, 7, 6, 5, 2, 2, 0}, 1},
      {{1, 4, 3, 3, 2, 3, 1, 2}, 0},
      {{1, 3 + 40, 33, 31, 7, 3, 1, 1}, 3},
      // The real U-Net input shapes, against the dense kernels on the materialised concat.
      {{2, 3 + 128, 64, 64, 24, 3, 1, 1}, 3, false},
      {{2, 128, 64, 64, 24, 3, 1, 1}, 0, false},
  };
  for (int it = 0; it < 25; ++it) {
    Conv2dGeom g = random_geom(rng);
    const int c_img = std::uniform_int_distribution<int>(0, g.c_in - 1)(rng);
    cases.push_back({g, c_img});
  }
  for (const Case& c : cases) check_broadcast(c.g, c.c_img, rng, c.naive);
}

}  // namespace
}  // namespace laof::nn::kernels
