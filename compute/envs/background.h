#pragma once
// Periodic background textures (R x R RGB tiles that wrap around exactly, so scrolling them is
// a pure translation). Each is a function of its arguments and the random stream.
#include <opencv2/core.hpp>

#include "envs/render.h"
#include "nn/rng.h"

namespace laof::envs {

// Horizontal bands bent by a sine: a + (b - a) * band(x, y). `bands` full periods vertically.
cv::Mat tile_waves(int R, Rgb a, Rgb b, int bands, nn::CounterRng& rng);
// Checkerboard of `cells` x `cells` squares (cells even), colours a and b, plus a faint noise.
cv::Mat tile_checker(int R, Rgb a, Rgb b, int cells, nn::CounterRng& rng);
// Smooth periodic noise (a sum of sinusoids with integer frequencies) between a and b.
cv::Mat tile_noise(int R, Rgb a, Rgb b, nn::CounterRng& rng);
// Diagonal stripes, `n` periods across the tile.
cv::Mat tile_stripes(int R, Rgb a, Rgb b, int n, nn::CounterRng& rng);
// Scatters `count` dots of radius r_units (world units) of colour `dot` onto a tile, wrapping.
void add_dots(cv::Mat& tile, Rgb dot, int count, double r_units, nn::CounterRng& rng);

}  // namespace laof::envs
