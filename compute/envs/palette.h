#pragma once
// Named colours of the tasks, and the HSV helpers used for colour jitter.
//
// The agent hues (tasks.h): green ~135 deg, purple ~280 deg, orange ~28 deg (+ white),
// yellow ~50 deg. Every other colour in a task keeps at least 40 degrees of hue from its agent's
// hue or has saturation or value too low to be mistaken for it; jitter moves hue by at most
// 12 degrees (Env::jitter), so that stays true with any color_jitter.
#include <algorithm>
#include <cmath>

#include "envs/render.h"

namespace laof::envs::palette {

// Agents.
inline constexpr Rgb kFishAgent{40, 200, 70};    // "green"
inline constexpr Rgb kChaseAgent{165, 60, 225};  // "purple"
inline constexpr Rgb kLeapAgent{245, 135, 25};   // "orange-white" (with kWhite)
inline constexpr Rgb kHeistAgent{50, 210, 80};   // "green"
inline constexpr Rgb kReachAgent{240, 205, 30};  // "yellow"
inline constexpr Rgb kWhite{245, 245, 245};
inline constexpr Rgb kBlack{15, 15, 15};

// Others.
inline constexpr Rgb kRed{220, 45, 45};
inline constexpr Rgb kOrange{240, 140, 30};
inline constexpr Rgb kYellow{230, 210, 40};
inline constexpr Rgb kPink{240, 110, 190};
inline constexpr Rgb kPurple{150, 70, 210};
inline constexpr Rgb kBlue{50, 90, 230};
inline constexpr Rgb kCyan{40, 200, 220};
inline constexpr Rgb kGreen{60, 200, 70};
inline constexpr Rgb kBrown{95, 62, 35};
inline constexpr Rgb kGray{120, 120, 125};
inline constexpr Rgb kDarkGray{55, 55, 60};

struct Hsv {
  float h = 0, s = 0, v = 0;  // h in degrees [0, 360), s and v in [0, 1]
};

inline Hsv to_hsv(Rgb c) {
  const float r = c.r / 255.f, g = c.g / 255.f, b = c.b / 255.f;
  const float mx = std::max({r, g, b}), mn = std::min({r, g, b}), d = mx - mn;
  Hsv o;
  o.v = mx;
  o.s = mx > 0 ? d / mx : 0;
  if (d > 0) {
    if (mx == r)
      o.h = 60.f * std::fmod((g - b) / d + 6.f, 6.f);
    else if (mx == g)
      o.h = 60.f * ((b - r) / d + 2.f);
    else
      o.h = 60.f * ((r - g) / d + 4.f);
  }
  return o;
}

inline Rgb to_rgb(Hsv h) {
  const float hh = std::fmod(std::fmod(h.h, 360.f) + 360.f, 360.f) / 60.f;
  const float s = std::clamp(h.s, 0.f, 1.f), v = std::clamp(h.v, 0.f, 1.f);
  const float c = v * s, x = c * (1 - std::fabs(std::fmod(hh, 2.f) - 1)), m = v - c;
  float r = 0, g = 0, b = 0;
  switch (static_cast<int>(hh) % 6) {
    case 0:
      r = c, g = x;
      break;
    case 1:
      r = x, g = c;
      break;
    case 2:
      g = c, b = x;
      break;
    case 3:
      g = x, b = c;
      break;
    case 4:
      r = x, b = c;
      break;
    default:
      r = c, b = x;
      break;
  }
  auto q = [&](float u) {
    return static_cast<uint8_t>(std::lround(std::clamp(u + m, 0.f, 1.f) * 255));
  };
  return {q(r), q(g), q(b)};
}

inline Rgb scale(Rgb c, float k) {
  auto q = [&](uint8_t u) {
    return static_cast<uint8_t>(std::clamp(std::lround(u * k), 0l, 255l));
  };
  return {q(c.r), q(c.g), q(c.b)};
}

inline Rgb mix(Rgb a, Rgb b, float t) {
  auto q = [&](uint8_t x, uint8_t y) {
    return static_cast<uint8_t>(std::lround(x + (static_cast<float>(y) - x) * t));
  };
  return {q(a.r, b.r), q(a.g, b.g), q(a.b, b.b)};
}

}  // namespace laof::envs::palette
