#include "methods/synthetic.h"

#include "nn/rng.h"

namespace laof::methods {

BatchSource rolling_noise(int s, uint64_t seed) {
  return [s, seed](int64_t step, int shard, int n) {
    nn::CounterRng rng(seed, {static_cast<uint64_t>(step), static_cast<uint64_t>(shard)});
    Batch b;
    b.obs_t = nn::Tensor::empty({n, 3, s, s});
    b.obs_t1 = nn::Tensor::empty({n, 3, s, s});
    b.flow = nn::Tensor::empty({n, 3, s, s});
    const int dy[4] = {-1, 1, 0, 0}, dx[4] = {0, 0, -1, 1};
    const float colour[4][3] = {
        {0.4f, -0.4f, 0.f}, {-0.4f, 0.4f, 0.f}, {0.f, 0.4f, -0.4f}, {0.4f, 0.f, 0.4f}};
    for (int i = 0; i < n; ++i) {
      const int a = static_cast<int>(rng.uniform_index(4));
      b.actions.push_back(a);
      const int64_t base = static_cast<int64_t>(i) * 3 * s * s;
      for (int j = 0; j < 3 * s * s; ++j) b.obs_t[base + j] = rng.uniform() - 0.5f;
      for (int c = 0; c < 3; ++c)
        for (int y = 0; y < s; ++y)
          for (int x = 0; x < s; ++x) {
            const int64_t o = base + (static_cast<int64_t>(c) * s + y) * s + x;
            b.obs_t1[o] = b.obs_t[base + (static_cast<int64_t>(c) * s + (y - dy[a] + s) % s) * s +
                                  (x - dx[a] + s) % s];
            b.flow[o] = colour[a][c];
          }
    }
    return b;
  };
}

}  // namespace laof::methods
