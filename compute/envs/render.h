#pragma once
// Scene description and the renderer that turns it into frames with exact ground truth.
//
// Coordinates. The world is 64 x 64 units; the render image is R x R pixels with
// R = obs_size * render_scale, so one unit is f = R / 64 render pixels. Pixel (x, y) has its
// centre at the point (x, y) (OpenCV's drawing convention). The camera adds an integer shake
// offset (sx, sy) in render pixels to everything, the background included.
//
// Layers, back to front: the background tile (periodic R x R texture, scrolled), the static
// layer (walls, lanes, items that never move; drawn once per change), then the dynamic
// objects in the order they were added. No anti-aliasing: every render pixel belongs to
// exactly one surface, recorded in an id map (0 background, 1 static layer, 2.. objects).
//
// Poses. An object is either pixel-rigid (a translation rounded to whole render pixels, its
// shapes rasterised at rounded offsets, so moving it moves its pixels exactly) or rigid
// (rotation + sub-pixel translation, drawn with 4 bits of sub-pixel precision: arm links).
// Either may carry a scale (sx, sy) applied to its shapes (negative: mirrored), so a sprite
// that grows or turns around has a pose change the flow describes.
//
// Ground-truth flow from frame t to t+1, for every render pixel p of frame t:
//   flow(p) = M(p) - p, where M = pose_{t+1} o pose_t^{-1} of the surface visible at p in t.
//   - pixel-rigid objects: M is the translation between their rounded positions, so warping
//     their pixels by the flow reproduces them exactly; when their scale changes (the fish
//     growing or turning around) M also scales / mirrors about the object's origin;
//   - the background: the change of its scroll offset plus the change of camera shake;
//   - the static layer: the change of camera shake;
//   - an object that is gone at t+1 (eaten, collected) moves as its "ghost" says (the task
//     reports where it would be; e.g. a fish keeps its velocity); without a ghost it is
//     treated as static;
//   - occlusion: the flow of p is the motion of the surface visible at p in frame t, also
//     where that surface is hidden at t+1 or leaves the image (the flow then points under
//     the occluder or outside the image). Surfaces that appear at t+1 (entering, revealed)
//     have no pixel in frame t and so no flow.
// Stored size (render_scale k > 1): the image is the area average of each k x k block
// (cv::INTER_AREA); the flow is the block's mean render flow divided by k (stored pixels);
// the mask is 1 where at least half of the block is agent. Colour changes (lighting, flicker,
// colour jitter, texture changes) are not motion: they leave the flow as it is.
#include <array>
#include <cstdint>
#include <initializer_list>
#include <opencv2/core.hpp>
#include <span>
#include <vector>

namespace laof::envs {

inline constexpr double kTwoPi = 6.283185307179586;  // angles and phases, radians

struct Rgb {
  uint8_t r = 0, g = 0, b = 0;
};

enum class ShapeKind : uint8_t { kRect, kCircle, kEllipse, kPoly };

// A filled shape in its object's local frame: a shape coordinate c is the world offset
// scale * c from the object's origin (scale 1 unless the object was begun scaled).
//   kRect:    v = {x0, y0, x1, y1}, covers [x0, x1) x [y0, y1)
//   kCircle:  v = {cx, cy, r}
//   kEllipse: v = {cx, cy, ax, ay} (axis-aligned semi-axes)
//   kPoly:    v = {x0, y0, x1, y1, ...}, n vertices (3..8), convex
struct Shape {
  ShapeKind kind = ShapeKind::kRect;
  uint8_t n = 0;
  Rgb color;
  std::array<float, 16> v{};
};

inline constexpr uint32_t kNoKey = 0xffffffffu;

struct SceneObject {
  uint32_t key = 0;         // identity across frames (unique within a frame)
  bool agent = false;       // part of the agent's mask
  bool pixel_rigid = true;  // see the header comment
  double x = 0, y = 0;      // world position of the local origin
  double angle = 0;         // radians, rigid objects only (+ rotates x towards y)
  double sx = 1, sy = 1;    // scale of the shapes (negative mirrors)
  uint32_t first_shape = 0, num_shapes = 0;
};

// Where a removed object would be at this frame (for the flow of the previous frame); its
// scale stays as it was.
struct Ghost {
  uint32_t key = 0;
  double x = 0, y = 0, angle = 0;
};

class Scene {
 public:
  void clear();
  // Starts an object; the shapes added next belong to it.
  void begin(uint32_t key, double x, double y, bool agent = false);
  // The same with the shapes scaled by (sx, sy) (world units per shape unit).
  void begin_scaled(uint32_t key, double x, double y, double sx, double sy, bool agent = false);
  void begin_rigid(uint32_t key, double x, double y, double angle, bool agent = false);
  void rect(float x0, float y0, float x1, float y1, Rgb c);
  void circle(float cx, float cy, float r, Rgb c);
  void ellipse(float cx, float cy, float ax, float ay, Rgb c);
  void poly(std::initializer_list<float> xy, Rgb c);
  void ghost(uint32_t key, double x, double y, double angle = 0);

  std::vector<SceneObject> objects;
  std::vector<Shape> shapes;
  std::vector<Ghost> ghosts;
  double bg_x = 0, bg_y = 0;            // background scroll offset, world units
  int bg_tile = 0;                      // which background tile
  float bg_gain = 1;                    // background brightness (flicker)
  std::array<float, 3> light{1, 1, 1};  // global lighting gain per channel (R, G, B)

 private:
  void add(const Shape& s);
};

class Renderer {
 public:
  // obs_size S, render scale k (R = S * k); ground_truth: also produce mask and flow.
  void configure(int obs_size, int render_scale, bool ground_truth);
  int obs_size() const { return S_; }
  int render_size() const { return R_; }
  double units_to_px() const { return f_; }  // render pixels per world unit
  bool ground_truth() const { return gt_; }

  // Background tiles: R x R CV_8UC3 RGB images, periodic (scrolling wraps around).
  void set_background_tiles(std::vector<cv::Mat> tiles);
  // Draws the static layer from a scene (its objects' poses are used as-is; id 1).
  void set_static(const Scene& s);
  void clear_static();

  // Renders `scene` with camera shake (sx, sy) render pixels as the next frame. `first`: the
  // first frame of an episode (no flow is computed; flow() is zero). Otherwise flow() becomes
  // the flow from the previous frame to this one.
  void render(const Scene& scene, int sx, int sy, bool first);

  // Stored-size results of the last render (row-major, RGB HWC).
  std::span<const uint8_t> obs() const { return {obs_.data(), obs_.size()}; }
  std::span<const uint8_t> mask() const { return {mask_.data(), mask_.size()}; }  // gt only
  std::span<const float> flow() const { return {flow_.data(), flow_.size()}; }    // gt only
  // The render-size frame (R x R x 3), equal to obs() when render_scale is 1.
  std::span<const uint8_t> render_obs() const;
  // Ids of the last frame's render pixels (R x R); for tests.
  const cv::Mat& id_map() const { return cur_.ids; }

 private:
  struct Pose {
    uint32_t key = kNoKey;
    bool agent = false, pixel_rigid = true;
    double tx = 0, ty = 0, angle = 0;  // render pixels
    double sx = 1, sy = 1;
  };
  struct Frame {
    cv::Mat img, ids;
    std::vector<Pose> poses;  // by id (0 background, 1 static, 2.. objects)
    std::vector<std::pair<uint32_t, uint16_t>> by_key;  // sorted (key, id)
    int sx = 0, sy = 0;
  };
  Pose pose_of(const SceneObject& o, int sx, int sy) const;
  void draw_object(const Scene& s, const SceneObject& o, const Pose& p, cv::Mat& img, cv::Mat* ids,
                   int id) const;
  void draw_background(const Scene& s, int sx, int sy);
  void compute_flow(const Scene& next);
  void reduce();

  int S_ = 64, k_ = 1, R_ = 64;
  double f_ = 1;
  bool gt_ = true;
  std::vector<cv::Mat> tiles_;
  cv::Mat static_img_, static_cover_;
  bool has_static_ = false;
  Frame cur_, prev_;
  std::vector<float> render_flow_;  // R*R*2 (k > 1)
  std::vector<uint8_t> obs_, mask_;
  std::vector<float> flow_;
  cv::Mat lut_;
};

}  // namespace laof::envs
