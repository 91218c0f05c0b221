// The GL raycaster against the CPU reference on constructed scenes: every mode and region, with
// the skipping switches on and off. Small images (64-96 px) so the suite stays fast on llvmpipe.
#include <gtest/gtest.h>

#include <random>
#include <set>
#include <thread>

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <random>

#include "renderer/core/phantoms.h"
#include "renderer/core/reference_renderer.h"
#include "renderer/gl/gl_raycaster.h"
#include "tests/gl/gl_compare.h"
#include "tests/gl/gl_fixture.h"

namespace lensroom::test {
namespace {

Assignment assign(const std::string& dataset, const std::string& tf, Mode mode = Mode::Volume) {
  Assignment a;
  a.dataset = dataset;
  a.transferFunction = tf;
  a.mode = mode;
  return a;
}

// Shepp-Logan head (float 0..1, 64^3 at 1 mm: R32F) as context, the same data through a second
// TF as focus, a cylinder lens facing the camera.
Scene headScene(int size = 64) {
  Scene s;
  Dataset d;
  d.id = "head";
  d.frames.push_back(std::make_shared<const Volume>(phantoms::sheppLogan(size)));
  s.datasets.push_back(d);
  TransferFunction ctx;
  ctx.colour = {{0.0, {0.9, 0.7, 0.6}}, {1.0, {1.0, 1.0, 1.0}}};
  ctx.opacity = {{0.05, 0.0}, {0.25, 0.08}, {1.0, 0.3}};
  TransferFunction foc;
  foc.colour = {{0.0, {0.2, 0.4, 1.0}}, {0.4, {1.0, 0.3, 0.2}}};
  foc.opacity = {{0.15, 0.0}, {0.3, 0.5}};
  s.transferFunctions["ctx"] = ctx;
  s.transferFunctions["foc"] = foc;
  User u;
  u.camera.eye = {20.0, -160.0, 30.0};
  u.camera.target = {0.0, 0.0, 0.0};
  u.camera.fovYDegrees = 30.0;
  u.viewport = {72, 64};
  u.lens.solid.shape = SolidShape::Cylinder;
  u.lens.solid.size = {24.0, 24.0, 40.0};
  u.lens.solid.pose.position = {4.0, -10.0, 3.0};
  u.lens.solid.pose.orientation = quaternionLookAlong(glm::dvec3(0, 1, 0), glm::dvec3(0, 0, 1));
  u.regions[Region::Context] = assign("head", "ctx");
  u.regions[Region::Focus] = assign("head", "foc");
  u.regions[Region::Trace] = assign("head", "foc");
  u.regions[Region::Sculpt] = assign("head", "foc", Mode::Hidden);
  for (auto& a : u.regions.assignment) {
    a.windowLevel = {0.8, 0.4};
    a.subvolumeFromHistory = false;
  }
  u.lensHistory.enabled = false;
  s.users.push_back(u);
  return s;
}

// Counts the background builds a raycaster reports (setOnBuilt), for tests that wait for them.
class BuildCounter {
 public:
  explicit BuildCounter(gl::GlRaycaster& r) {
    r.setOnBuilt([this] {
      std::lock_guard<std::mutex> lock(m_);
      ++built_;
      cv_.notify_all();
    });
  }
  // Waits until at least n builds have been reported since the start or the last reset().
  bool waitFor(int n, std::chrono::milliseconds limit = std::chrono::minutes(5)) {
    std::unique_lock<std::mutex> lock(m_);
    return cv_.wait_for(lock, limit, [&] { return built_ >= n; });
  }
  int count() {
    std::lock_guard<std::mutex> lock(m_);
    return built_;
  }
  void reset() {
    std::lock_guard<std::mutex> lock(m_);
    built_ = 0;
  }

 private:
  std::mutex m_;
  std::condition_variable cv_;
  int built_ = 0;
};

class GlRaycasterGlTest : public GlRaycasterTest {
 protected:
  // Floor 40 dB (the aim) for every case: the GL march runs in float with llvmpipe's
  // texture filtering and a 4096-entry TF table against a double-precision reference and measures
  // 68-87 dB here (max 1-3 levels), so 40 dB leaves room for other drivers' filtering while still
  // failing on any real mistake (a wrong region, slice or blend costs 15-30 dB at these sizes).
  Comparison check(const Scene& s, const std::string& name, double floorDb = 40.0,
                   RenderSettings settings = {}) {
    settings.step = settings.step > 0 ? settings.step : 0.5;
    const FrameSnapshot snap = makeSnapshot(s, "main");
    return compareWithReference(*glr_, snap, settings, floorDb, name);
  }
};

TEST_F(GlRaycasterGlTest, ContextOnlyVolumeMatchesTheReference) {
  Scene s = headScene();
  s.users[0].lens.enabled = false;
  check(s, "gl_context_only");
}

TEST_F(GlRaycasterGlTest, FocusPlusContextMatchesTheReference) {
  check(headScene(), "gl_focus_context");
}

TEST_F(GlRaycasterGlTest, UnshadedAndOrthographicMatch) {
  Scene s = headScene();
  s.users[0].camera.projection = Projection::Orthographic;
  s.users[0].camera.orthoHeightMm = 90.0;
  RenderSettings r;
  r.shading = false;
  check(s, "gl_ortho_unshaded", 40.0, r);
}

TEST_F(GlRaycasterGlTest, ShadingIsExactInTheOuterHalfVoxel) {
  // A volume of 3 slices seen along its thin axis: a third of every ray lies within half a voxel
  // of a face, where the shading texel's clamped gradient is (1 - t) times off unless corrected
  // (fmri-focus-context-4d measured 39.4 dB against 54.8 for central differences without it).
  Scene s = headScene();
  Volume v;
  v.dims = {24, 20, 3};
  v.voxels.resize(v.voxelCount());
  for (int k = 0; k < 3; ++k) {
    for (int j = 0; j < 20; ++j) {
      for (int i = 0; i < 24; ++i) {
        v.voxels[v.index(i, j, k)] =
            static_cast<float>(0.5 + 0.3 * std::sin(0.4 * i + 0.9 * k) * std::cos(0.3 * j));
      }
    }
  }
  v.worldFromVoxel = glm::dmat4(glm::dvec4(3, 0, 0, 0), glm::dvec4(0, 3, 0, 0),
                                glm::dvec4(0, 0, 8, 0), glm::dvec4(-34.5, -28.5, -8, 1));
  s.datasets[0].frames = {std::make_shared<const Volume>(std::move(v))};
  s.transferFunctions["ctx"].opacity = {{0.2, 0.1}, {0.8, 0.6}};
  User& u = s.users[0];
  u.lens.enabled = false;
  u.camera.projection = Projection::Orthographic;
  u.camera.orthoHeightMm = 70.0;
  u.camera.eye = {0.0, 0.0, 100.0};
  u.camera.target = {0.0, 0.0, 0.0};
  u.camera.up = {0.0, 1.0, 0.0};
  u.regions[Region::Context].shading = true;
  const Comparison c = check(s, "gl_thin_volume_shading", 60.0);
  // The case means something only if shading shapes the image.
  RenderSettings flat;
  flat.step = 0.5;
  flat.shading = false;
  const Image unshaded = ReferenceRenderer().render(makeSnapshot(s, "main"), flat).image;
  EXPECT_LT(compareImages(unshaded, c.reference.image).rgb.psnr, 35.0);
}

TEST_F(GlRaycasterGlTest, SliceInTheLensAtAnOrientation) {
  Scene s = headScene();
  s.users[0].lens.solid.pose.orientation =
      quaternionLookAlong(glm::normalize(glm::dvec3(0.3, 1.0, -0.4)), glm::dvec3(0, 0, 1));
  s.users[0].regions[Region::Focus].mode = Mode::Slice;
  s.users[0].regions[Region::Focus].sliceDepth = 0.4;
  check(s, "gl_slice");
}

TEST_F(GlRaycasterGlTest, SubvolumeWithBackSliceAndChromadepth) {
  Scene s = headScene();
  Assignment& f = s.users[0].regions[Region::Focus];
  f.mode = Mode::Subvolume;
  f.subvolumeFront = 0.3;
  f.subvolumeBack = 0.7;
  f.chromadepth = true;
  check(s, "gl_subvolume");
}

TEST_F(GlRaycasterGlTest, HiddenContextInnerExplorationWithTheCameraInside) {
  Scene s = headScene();
  User& u = s.users[0];
  u.regions[Region::Context].mode = Mode::Hidden;
  u.lens.solid.shape = SolidShape::Sphere;
  u.lens.solid.size = glm::dvec3(40.0);
  u.lens.solid.pose.position = {0.0, -5.0, 0.0};
  u.camera.eye = {0.0, -15.0, 2.0};  // inside the head and inside the lens
  u.camera.target = {0.0, 20.0, 0.0};
  u.camera.fovYDegrees = 70.0;
  check(s, "gl_inner");
}

TEST_F(GlRaycasterGlTest, HiddenFocusCarvesTheContext) {
  Scene s = headScene();
  s.users[0].regions[Region::Focus].mode = Mode::Hidden;
  check(s, "gl_carve");
}

// Other users' lenses in one frame (the bird's-eye view): each renders in its owner's focus
// assignment and frame, below the own lens and in list order among themselves.
TEST_F(GlRaycasterGlTest, OtherUsersLensesInOneFrame) {
  Scene s = headScene();
  const User main = s.users[0];
  auto other = [&](const std::string& id, SolidShape shape, glm::dvec3 size, glm::dvec3 position,
                   Mode mode) {
    User u = main;
    u.id = id;
    u.lens.solid.shape = shape;
    u.lens.solid.size = size;
    u.lens.solid.pose.position = position;
    u.regions[Region::Focus].mode = mode;
    return u;
  };
  User a = other("a", SolidShape::Box, {20, 20, 30}, {-18, -5, 0}, Mode::Slice);
  a.lens.solid.pose.orientation =
      quaternionLookAlong(glm::normalize(glm::dvec3(0.3, 1.0, -0.4)), glm::dvec3(0, 0, 1));
  a.regions[Region::Focus].sliceDepth = 0.3;
  // b overlaps main's lens; c lies around a's slice.
  User b = other("b", SolidShape::Sphere, glm::dvec3(26), {14, 0, -12}, Mode::Subvolume);
  b.regions[Region::Focus].subvolumeFront = 0.2;
  b.regions[Region::Focus].subvolumeBack = 0.8;
  b.regions[Region::Focus].chromadepth = true;
  User c = other("c", SolidShape::Box, glm::dvec3(12), {-20, -10, 2}, Mode::Hidden);
  User d = other("d", SolidShape::Box, glm::dvec3(30), {0, 0, 0}, Mode::Volume);
  d.lens.enabled = false;  // shows nothing
  s.users = {main, a, b, c, d};
  s.users[0].showsLensesOf = {"a", "b", "c", "d"};
  const Comparison listed = check(s, "gl_shown_lenses");
  s.users[0].showsLensesOf = {"c", "b", "a"};  // c now wins where it overlaps a
  const Comparison reordered = check(s, "gl_shown_lenses_order");
  EXPECT_NE(listed.reference.image.rgba, reordered.reference.image.rgba) << "the order shows";
  // More than the shader's 8 shown-lens regions: refused, not drawn in part.
  for (int i = 0; i < 9; ++i) {
    s.users.push_back(
        other("x" + std::to_string(i), SolidShape::Box, glm::dvec3(4), {0, 0, 0}, Mode::Volume));
    s.users[0].showsLensesOf.push_back(s.users.back().id);
  }
  EXPECT_THROW(glr_->render(makeSnapshot(s, "main"), RenderSettings{}), std::invalid_argument);
}

TEST_F(GlRaycasterGlTest, ContextClipAndGridSlice) {
  Scene s = headScene();
  User& u = s.users[0];
  Solid clip;
  clip.shape = SolidShape::Box;
  clip.size = {50.0, 40.0, 45.0};
  clip.pose.orientation = quaternionFromAxisAngle(glm::dvec3(0, 0, 1), 0.4);
  u.regions.contextClip = clip;
  check(s, "gl_clip");
  u.regions.contextClip.reset();
  u.regions[Region::Context].mode = Mode::Slice;  // the grid frame: a k slice
  u.regions[Region::Context].sliceDepth = 0.55;
  u.camera.eye = {20.0, -40.0, 160.0};
  check(s, "gl_context_slice");
}

TEST_F(GlRaycasterGlTest, TraceBlendsOverContext) {
  Scene s = headScene();
  User& u = s.users[0];
  u.lensHistory.enabled = true;
  for (int i = 0; i < 5; ++i) {
    Pose p = u.lens.solid.pose;
    p.position += glm::dvec3(-6.0 * (i + 1), 0.0, 4.0 * (i + 1));
    u.lensHistory.entries.push_back({i * 100000, p});
  }
  s.nowUs = 500000;
  u.regions.traceBlend.wUser = 0.6;
  u.regions.traceBlend.distanceFalloffMm = 60.0;
  check(s, "gl_trace");
  RenderSettings r;
  r.traceBlending = false;
  check(s, "gl_trace_unblended", 40.0, r);
}

TEST_F(GlRaycasterGlTest, SculptUnionExactAndParity) {
  Scene s = headScene();
  for (int i = 0; i < 6; ++i) {
    Solid sol;
    sol.shape = i % 2 ? SolidShape::Sphere : SolidShape::Box;
    sol.size = glm::dvec3(16.0);
    sol.pose.position = {-15.0 + 6.0 * i, -20.0 + 3.0 * i, -8.0 + 2.5 * i};
    s.sculpt.saved.push_back(sol);
  }
  s.users[0].lens.solid.pose.position = {20.0, -10.0, 10.0};
  check(s, "gl_sculpt_hidden");
  s.users[0].regions[Region::Sculpt].mode = Mode::Volume;
  check(s, "gl_sculpt_volume");
  s.sculpt.method = SculptMethod::ParityFloat;
  check(s, "gl_sculpt_parity");
}

// Sculpt poses that stress a union: nested, coincident (the same pose twice), touching (boxes
// sharing a face), overlapping, plus `extra` small solids spread through the head.
std::vector<Solid> hostilePoses(int extra) {
  std::vector<Solid> v;
  Solid big;
  big.shape = SolidShape::Box;
  big.size = glm::dvec3(20.0);
  big.pose.position = {-8.0, 0.0, 0.0};
  v.push_back(big);
  Solid nested = big;
  nested.shape = SolidShape::Sphere;
  nested.size = glm::dvec3(10.0);
  v.push_back(nested);
  v.push_back(big);  // coincident
  Solid touching = big;
  touching.pose.position.x += 20.0;  // shares the face x = 2
  v.push_back(touching);
  Solid cyl;
  cyl.shape = SolidShape::Cylinder;
  cyl.size = {8.0, 8.0, 30.0};
  cyl.pose.position = {10.0, 0.0, 12.0};
  v.push_back(cyl);
  for (int i = 0; i < extra; ++i) {
    Solid s;
    s.shape = static_cast<SolidShape>(i % 3);
    s.size = glm::dvec3(4.0 + (i % 5));
    // A deterministic scatter through the head's box (+-32 mm).
    s.pose.position = {-26.0 + std::fmod(i * 7.31, 52.0), -26.0 + std::fmod(i * 3.77, 52.0),
                       -26.0 + std::fmod(i * 5.13, 52.0)};
    s.pose.orientation = glm::normalize(glm::dquat(1.0, 0.1 * (i % 7), 0.05 * (i % 3), 0.0));
    v.push_back(s);
  }
  return v;
}

// Pixels whose "ray meets the sculpt union" differs between two renderings of the mask scene,
// counted away from a one-pixel band around the reference mask's edges.
int misclassified(const Image& gl, const Image& ref) {
  auto on = [](const Image& im, int x, int y) { return im.pixel(x, y)[0] > 127; };
  int bad = 0;
  for (int y = 1; y + 1 < ref.height; ++y) {
    for (int x = 1; x + 1 < ref.width; ++x) {
      bool edge = false;
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) edge |= on(ref, x + dx, y + dy) != on(ref, x, y);
      }
      if (!edge && on(gl, x, y) != on(ref, x, y)) ++bad;
    }
  }
  return bad;
}

TEST_F(GlRaycasterGlTest, SculptUnionExactAndFieldAtManyPoses) {
  // Mask scene: context hidden, no lens, the sculpt region opaque red: a pixel is red exactly when
  // its ray meets the union inside the head's box.
  Scene s = headScene();
  TransferFunction red;
  red.colour = {{0.0, {1.0, 0.0, 0.0}}};
  red.opacity = {{0.0, 1.0}};
  s.transferFunctions["red"] = red;
  User& u = s.users[0];
  u.lens.enabled = false;
  u.regions[Region::Context].mode = Mode::Hidden;
  u.regions[Region::Sculpt] = assign("head", "red");
  u.regions[Region::Sculpt].shading = false;
  ReferenceRenderer ref;
  for (int extra : {0, 35, 195}) {  // 5, 40, 200 poses (1000 and more: sculpt_gltest.cpp)
    s.sculpt.saved = hostilePoses(extra);
    const FrameSnapshot snapExact = makeSnapshot(s, "main");
    RenderSettings settings;
    const Image truth = ref.render(snapExact, settings).image;
    for (SculptMethod m : {SculptMethod::Exact, SculptMethod::Field}) {
      s.sculpt.method = m;
      const Image img = glr_->render(makeSnapshot(s, "main"), settings).image;
      const int bad = misclassified(img, truth);
      std::printf("sculpt %zu poses, method %d: %d misclassified pixels\n", s.sculpt.saved.size(),
                  static_cast<int>(m), bad);
      // Exact: none. Field: the boundary moves by at most SculptField::boundMm / |grad f|
      // (sculpt_field.h), 1-2 mm here, while a pixel spans ~0.9 mm at the head: a band of up to
      // two pixels along silhouettes may flip, so the field is held to 2 % of the image, and the
      // exact method to zero (tests/gl/sculpt_gltest.cpp holds it to the bound itself).
      if (m == SculptMethod::Exact) {
        EXPECT_EQ(bad, 0) << s.sculpt.saved.size() << " poses";
      } else {
        EXPECT_LE(bad, truth.width * truth.height / 50) << s.sculpt.saved.size() << " poses";
      }
    }
    s.sculpt.method = SculptMethod::Exact;
  }
}

TEST_F(GlRaycasterGlTest, SmallIntegerDataThroughR16AndLabels) {
  // The sphere phantom is 0/1: stored as R16 (offset 0, scale 65535), never R8, whose 8-bit
  // filtering on llvmpipe makes steps between 0 and 1; as labels it is sampled nearest.
  Scene s = headScene();
  Dataset d;
  d.id = "ball";
  d.frames.push_back(std::make_shared<const Volume>(phantoms::sphere(48, 16.0, 1.0f)));
  d.registration = glm::dmat4(1.0);
  s.datasets.push_back(d);
  TransferFunction lab;
  lab.kind = TransferFunction::Kind::Labels;
  lab.labels[1] = {1.0, 0.8, 0.1, 0.4};
  s.transferFunctions["lab"] = lab;
  s.users[0].regions[Region::Focus] = assign("ball", "lab");
  check(s, "gl_labels");
}

TEST_F(GlRaycasterGlTest, SkippingSwitchesDoNotChangeTheImage) {
  // Brick skipping only drops samples of zero opacity and segment skipping only drops hidden
  // pieces, so the images must be identical with the switches off (one 8-bit level allowed where
  // a skipped sample position is recomputed from a different sample index in float).
  Scene s = headScene();
  s.users[0].regions[Region::Focus].mode = Mode::Hidden;
  const FrameSnapshot snap = makeSnapshot(s, "main");
  RenderSettings r;
  const RenderResult fast = glr_->render(snap, r);
  glr_->options().brickSkipping = false;
  glr_->options().segmentSkipping = false;
  const RenderResult slow = glr_->render(snap, r);
  const ImageMetrics m = compareImages(fast.image, slow.image);
  EXPECT_LE(m.rgb.maxAbs, 1);
  EXPECT_LT(fast.stats.samples, slow.stats.samples);
}

TEST_F(GlRaycasterGlTest, SplitSubmitCollectGivesRenderImagesInOrder) {
  // Two different frames (the lens moved) through render(), then both submitted before either is
  // collected: the second frame's draw and counter reset must not reach the first one's pixels or
  // sample count. Identical bytes, not a PSNR: the same shader on the same data.
  Scene s = headScene();
  const FrameSnapshot a = makeSnapshot(s, "main");
  s.users[0].lens.solid.pose.position += glm::dvec3(8.0, 0.0, -6.0);
  const FrameSnapshot b = makeSnapshot(s, "main");
  for (bool compute : {false, true}) {
    glr_->options().compute = compute;
    const RenderResult ra = glr_->render(a, {});
    const RenderResult rb = glr_->render(b, {});
    ASSERT_NE(ra.image.rgba, rb.image.rgba)
        << "the two frames must differ for the test to mean anything";
    glr_->submit(a, {});
    glr_->submit(b, {});
    EXPECT_EQ(glr_->pending(), 2u);
    EXPECT_THROW(glr_->submit(a, {}), std::logic_error);  // past kMaxInFlight
    EXPECT_THROW(glr_->render(a, {}), std::logic_error);  // render() needs none pending
    const RenderResult sa = glr_->collect();
    const RenderResult sb = glr_->collect();
    EXPECT_EQ(sa.image.rgba, ra.image.rgba) << "compute " << compute;
    EXPECT_EQ(sb.image.rgba, rb.image.rgba) << "compute " << compute;
    EXPECT_EQ(sa.stats.samples, ra.stats.samples);
    EXPECT_EQ(sb.stats.samples, rb.stats.samples);
    EXPECT_THROW(glr_->collect(), std::logic_error);
  }
  // Bad input throws from submit() and leaves nothing pending.
  FrameSnapshot bad = a;
  bad.userId = "nobody";
  EXPECT_THROW(glr_->submit(bad, {}), std::invalid_argument);
  EXPECT_EQ(glr_->pending(), 0u);
}

// prepare() is the render thread's question "would this frame draw at once, or does it wait for a
// build elsewhere?". Without background builds render() builds what it needs, so the answer is
// yes; with them the variant is built on the builder's own thread and context, and the frames
// afterwards are byte for byte what a raycaster without a builder draws.
TEST_F(GlRaycasterGlTest, PrepareBuildsVariantsOnTheBuilderThread) {
  Scene s = headScene();
  const FrameSnapshot focus = makeSnapshot(s, "main");
  s.users[0].lens.enabled = false;
  const FrameSnapshot contextOnly = makeSnapshot(s, "main");
  EXPECT_TRUE(glr_->prepare(focus, {})) << "no builder: render() builds it";
  const RenderResult plain = glr_->render(focus, {});
  EXPECT_EQ(glr_->compileStats().programs, 1);

  gl::GlOptions o;
  o.backgroundBuilds = true;
  gl::GlRaycaster background(o);
  BuildCounter builds(background);
  EXPECT_FALSE(background.prepare(focus, {}));
  EXPECT_FALSE(background.prepare(focus, {})) << "asked twice, built once";
  EXPECT_FALSE(background.prepare(contextOnly, {}));
  ASSERT_TRUE(builds.waitFor(2));
  EXPECT_EQ(background.buildsPending(), 0u);
  EXPECT_EQ(builds.count(), 2);
  EXPECT_TRUE(background.prepare(focus, {}));
  EXPECT_TRUE(background.prepare(contextOnly, {}));
  EXPECT_EQ(background.compileStats().programs, 0) << "the builder's programs are its own";
  EXPECT_EQ(background.render(focus, {}).image.rgba, plain.image.rgba);
  EXPECT_EQ(background.render(contextOnly, {}).image.rgba,
            glr_->render(contextOnly, {}).image.rgba);
  EXPECT_EQ(background.compileStats().uploads, 0)
      << "textures, shading texels and brick masks came from the builder";
  // The same variant with a new transfer function: only a brick mask is missing, and the builder
  // makes it too.
  Scene s2 = *focus.scene;
  s2.transferFunctions["ctx"].opacity = {{0.3, 0.0}, {1.0, 0.3}};
  const FrameSnapshot newTf = makeSnapshot(s2, "main");
  EXPECT_FALSE(background.prepare(newTf, {}));
  ASSERT_TRUE(builds.waitFor(3));
  EXPECT_TRUE(background.prepare(newTf, {}));
  EXPECT_EQ(background.render(newTf, {}).image.rgba, glr_->render(newTf, {}).image.rgba);
  EXPECT_EQ(background.compileStats().uploads, 0);
  EXPECT_EQ(background.compileStats().programs, 0);
  // A frame that cannot be rendered is "ready": render() says what is wrong.
  FrameSnapshot bad = focus;
  bad.userId = "nobody";
  EXPECT_TRUE(background.prepare(bad, {}));
  EXPECT_THROW(background.render(bad, {}), std::invalid_argument);
}

// A volume left unused long enough is evicted; when a frame needs it again, the builder makes its
// uploads again (the render thread would stop every view for them), though it made them once.
TEST_F(GlRaycasterGlTest, AnEvictedVolumeComesBackFromTheBuilder) {
  Scene s = headScene();
  Dataset other;
  other.id = "other";
  other.frames.push_back(std::make_shared<const Volume>(phantoms::sheppLogan(16)));
  s.datasets.push_back(other);
  const FrameSnapshot focus = makeSnapshot(s, "main");
  Scene away = s;
  away.users[0].lens.enabled = false;
  away.users[0].regions[Region::Context] = assign("other", "ctx");
  FrameSnapshot elsewhere = makeSnapshot(away, "main");
  elsewhere.viewport = {8, 8};

  gl::GlOptions o;
  o.backgroundBuilds = true;
  gl::GlRaycaster background(o);
  BuildCounter builds(background);
  EXPECT_FALSE(background.prepare(focus, {}));
  EXPECT_FALSE(background.prepare(elsewhere, {}));
  ASSERT_TRUE(builds.waitFor(2));
  ASSERT_TRUE(background.prepare(focus, {}));
  const RenderResult first = background.render(focus, {});
  // Long enough away from the head volume for the raycaster to give its textures back.
  for (int i = 0; i < 70; ++i) {
    ASSERT_TRUE(background.prepare(elsewhere, {}));
    (void)background.render(elsewhere, {});
  }
  ASSERT_FALSE(background.prepare(focus, {})) << "the head volume's uploads were given back";
  ASSERT_TRUE(builds.waitFor(3));
  EXPECT_TRUE(background.prepare(focus, {}));
  EXPECT_EQ(background.render(focus, {}).image.rgba, first.image.rgba);
  EXPECT_EQ(background.compileStats().uploads, 0)
      << "the render thread made uploads itself after the eviction";
  EXPECT_EQ(background.compileStats().programs, 0);
}

// A frame someone waits for (prepare()) never queues behind guesses (prefetch()): a build cannot
// be interrupted and takes seconds when it is cold or has a large volume to upload, so guesses
// have a builder of their own, which starts one only while no wanted build is queued. prepare()
// waits buildWaitMs for the build it queued.
TEST_F(GlRaycasterGlTest, AWantedBuildDoesNotQueueBehindGuesses) {
  Scene s = headScene(32);
  // The first guess shows a large volume that nothing has uploaded yet: its build makes that
  // volume's texture, shading texel and bricks (seconds on llvmpipe), whatever the driver's
  // shader cache holds. The wanted frame needs only the head, already uploaded.
  Dataset big;
  big.id = "big";
  big.frames.push_back(std::make_shared<const Volume>(phantoms::sheppLogan(192)));
  s.datasets.push_back(big);
  std::vector<FrameSnapshot> guesses;
  for (Mode m : {Mode::Volume, Mode::Slice, Mode::Subvolume, Mode::Hidden}) {
    Scene g = s;
    g.users[0].regions[Region::Focus].mode = m;
    if (guesses.empty()) g.users[0].regions[Region::Focus].dataset = "big";
    guesses.push_back(makeSnapshot(g, "main"));
  }
  Scene w = s;
  w.users[0].lens.enabled = false;
  w.users[0].regions[Region::Context].mode = Mode::Slice;
  const FrameSnapshot wanted = makeSnapshot(w, "main");
  // The head's uploads first, so that the wanted build is a compile only.
  Scene c = s;
  c.users[0].lens.enabled = false;
  const FrameSnapshot first = makeSnapshot(c, "main");
  std::set<std::string> keys = {glr_->variantOf(first, {}).key, glr_->variantOf(wanted, {}).key};
  for (const FrameSnapshot& g : guesses) keys.insert(glr_->variantOf(g, {}).key);
  ASSERT_GE(keys.size(), 5u) << "the wanted frame and each guess have variants of their own";

  gl::GlOptions o;
  o.backgroundBuilds = true;
  o.buildWaitMs = 5 * 60 * 1000.0;  // prepare() returns when the build is done
  gl::GlRaycaster background(o);
  BuildCounter builds(background);
  ASSERT_TRUE(background.prepare(first, {}));
  ASSERT_TRUE(builds.waitFor(1, std::chrono::minutes(1)));
  builds.reset();
  for (const FrameSnapshot& g : guesses) background.prefetch(g, {});
  EXPECT_EQ(background.buildsPending(), guesses.size());
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // the first guess has started
  ASSERT_TRUE(background.prepare(wanted, {})) << "built within the wait";
  // Every guess is still queued or building: the wanted build did not wait for the one being
  // built (a second of uploads), nor did another start before it.
  EXPECT_EQ(background.buildsPending(), guesses.size());
  EXPECT_EQ(background.render(wanted, {}).image.rgba, glr_->render(wanted, {}).image.rgba);
  // A guess still queued that becomes wanted is built next, on the wanted builder.
  ASSERT_TRUE(background.prepare(guesses.back(), {}));
  EXPECT_EQ(background.render(guesses.back(), {}).image.rgba,
            glr_->render(guesses.back(), {}).image.rgba);
  EXPECT_EQ(background.compileStats().programs, 0) << "nothing was built on this thread";
  EXPECT_EQ(background.compileStats().uploads, 0);
}

// Also for images the fragment path draws across a corner of llvmpipe's 64x64 bins (one bin or
// less wide or high: 64x64, 40x24, 72x64) and ones it draws at the framebuffer's corner (96x96).
TEST_F(GlRaycasterGlTest, FragmentPathMatchesComputePath) {
  for (const Viewport v :
       {Viewport{72, 64}, Viewport{64, 64}, Viewport{40, 24}, Viewport{96, 96}}) {
    FrameSnapshot snap = makeSnapshot(headScene(), "main");
    snap.viewport = v;
    glr_->options().compute = true;
    const RenderResult c = glr_->render(snap, {});
    glr_->options().compute = false;
    const RenderResult f = glr_->render(snap, {});
    ASSERT_GT(c.stats.samples, 0u);
    ASSERT_EQ(f.image.width, v.width);
    ASSERT_EQ(f.image.height, v.height);
    EXPECT_EQ(f.stats.samples, c.stats.samples) << v.width << "x" << v.height;
    const ImageMetrics m = compareImages(c.image, f.image);
    // The same shader code on the same rasteriser: identical up to one 8-bit level (fragment and
    // compute may evaluate derivatives-free float expressions with different fusing).
    EXPECT_LE(m.rgb.maxAbs, 1) << v.width << "x" << v.height;
  }
}

// A band of rows (a full-quality frame drawn in pieces) is those rows of the whole frame, on both
// paths, at a size spanning llvmpipe's bins and at one drawn across a bin corner.
TEST_F(GlRaycasterGlTest, ABandIsTheWholeFramesRows) {
  for (const bool compute : {false, true}) {
    for (const Viewport v : {Viewport{96, 80}, Viewport{40, 24}}) {
      glr_->options().compute = compute;
      FrameSnapshot snap = makeSnapshot(headScene(), "main");
      snap.viewport = v;
      const RenderResult all = glr_->render(snap, {});
      ASSERT_EQ(all.image.height, v.height);
      const int third = v.height / 3;
      std::int64_t samples = 0;
      for (const auto& [b, e] : {std::pair{0, third}, {third, third + 1}, {third + 1, v.height}}) {
        RenderSettings band;
        band.rowBegin = b;
        band.rowEnd = e;
        const RenderResult r = glr_->render(snap, band);
        ASSERT_EQ(r.image.width, v.width);
        ASSERT_EQ(r.image.height, e - b);
        const auto row = static_cast<std::ptrdiff_t>(v.width) * 4;
        EXPECT_TRUE(
            std::equal(r.image.rgba.begin(), r.image.rgba.end(), all.image.rgba.begin() + b * row))
            << (compute ? "compute" : "fragment") << " " << v.width << "x" << v.height << " rows "
            << b << ".." << e;
        samples += static_cast<std::int64_t>(r.stats.samples);
      }
      EXPECT_EQ(samples, static_cast<std::int64_t>(all.stats.samples))
          << (compute ? "compute" : "fragment") << " " << v.width << "x" << v.height;
    }
  }
}

}  // namespace
}  // namespace lensroom::test
