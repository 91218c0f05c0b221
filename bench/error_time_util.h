#pragma once
// Shared pieces of the error-against-time benchmarks (error_time.cpp, error_time_peer.cpp,
// dissertation.cpp): repeated timing after warm-up, the reference at a fine step, images compared
// at display size, the Pareto front and the machine description.
#include <fmt/core.h>
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <string>
#include <vector>

#include "renderer/core/image.h"
#include "renderer/core/renderer.h"

namespace lensroom::bench {

// Median, min and max of repeated frames after `warmup` frames that are not counted (they upload
// volumes, compile shaders, build brick masks).
struct Timing {
  double medianMs = 0, minMs = 0, maxMs = 0;
  std::int64_t samples = 0;
  Image image;  // the last frame
  int width = 0, height = 0;
};

inline Timing timeFrames(Renderer& r, const FrameSnapshot& snap, const RenderSettings& s,
                         int frames, int warmup = 1) {
  RenderResult last;
  for (int i = 0; i < warmup; ++i) last = r.render(snap, s);
  std::vector<double> ms;
  for (int f = 0; f < std::max(1, frames); ++f) {
    last = r.render(snap, s);
    ms.push_back(last.stats.ms);
  }
  std::sort(ms.begin(), ms.end());
  Timing t;
  t.medianMs =
      ms.size() % 2 ? ms[ms.size() / 2] : 0.5 * (ms[ms.size() / 2 - 1] + ms[ms.size() / 2]);
  t.minMs = ms.front();
  t.maxMs = ms.back();
  t.samples = last.stats.samples;
  t.width = last.stats.width;
  t.height = last.stats.height;
  t.image = std::move(last.image);
  return t;
}

// Bilinear resampling to w x h (pixel centres aligned): a frame rendered at a lower resolution
// scale is compared as it is shown, stretched to the viewport.
inline Image resizeBilinear(const Image& src, int w, int h) {
  if (src.width == w && src.height == h) return src;
  Image out(w, h);
  for (int y = 0; y < h; ++y) {
    const double sy = std::clamp((y + 0.5) * src.height / h - 0.5, 0.0, src.height - 1.0);
    const int y0 = static_cast<int>(sy), y1 = std::min(y0 + 1, src.height - 1);
    const double fy = sy - y0;
    for (int x = 0; x < w; ++x) {
      const double sx = std::clamp((x + 0.5) * src.width / w - 0.5, 0.0, src.width - 1.0);
      const int x0 = static_cast<int>(sx), x1 = std::min(x0 + 1, src.width - 1);
      const double fx = sx - x0;
      for (int c = 0; c < 4; ++c) {
        const double v = (1 - fy) * ((1 - fx) * src.pixel(x0, y0)[c] + fx * src.pixel(x1, y0)[c]) +
                         fy * ((1 - fx) * src.pixel(x0, y1)[c] + fx * src.pixel(x1, y1)[c]);
        out.pixel(x, y)[c] = static_cast<std::uint8_t>(std::lround(v));
      }
    }
  }
  return out;
}

// Error of `img` (any size) against `truth`, at the truth's size.
inline ImageMetrics errorAgainst(const Image& img, const Image& truth) {
  return compareImages(resizeBilinear(img, truth.width, truth.height), truth);
}

// Pareto front over (time, error): a point is on it when no other point is both at most as slow
// and at least as accurate with one of the two strictly better. Lower time, higher PSNR.
inline std::vector<bool> paretoFront(const std::vector<double>& ms,
                                     const std::vector<double>& psnr) {
  std::vector<bool> on(ms.size(), true);
  for (std::size_t i = 0; i < ms.size(); ++i) {
    for (std::size_t j = 0; j < ms.size(); ++j) {
      if (i == j) continue;
      if (ms[j] <= ms[i] && psnr[j] >= psnr[i] && (ms[j] < ms[i] || psnr[j] > psnr[i])) {
        on[i] = false;
        break;
      }
    }
  }
  return on;
}

// "Intel(R) Xeon(R) ..." from /proc/cpuinfo, with the number of online cores.
inline std::string cpuModel() {
  std::ifstream in("/proc/cpuinfo");
  std::string line, model = "unknown CPU";
  int cores = 0;
  while (std::getline(in, line)) {
    if (line.rfind("model name", 0) == 0) {
      const auto c = line.find(':');
      if (c != std::string::npos) model = line.substr(c + 2);
      ++cores;
    }
  }
  return fmt::format("{} ({} logical cores)", model, cores);
}

inline std::string psnrText(double psnr) {
  return std::isfinite(psnr) ? fmt::format("{:.1f}", psnr) : std::string("inf");
}

// A JSON-safe number (PSNR of identical images is +infinity).
inline double finiteOr(double v, double fallback) {
  return std::isfinite(v) ? v : fallback;
}

// Options shared by the benches: --frames N, --warmup N, --size N, --out DIR, --quick.
struct CommonArgs {
  int frames = 5;
  int warmup = 1;
  int size = 256;  // a bench with another default sets it before addCommon()
  bool quick = false;
  std::string outDir = "out/bench";
};

// Adds the shared options to a bench's command line (protocol/cli.h parses it); --size only with
// withSize.
inline void addCommon(CLI::App& app, CommonArgs& a, bool withSize = true) {
  app.add_option("--frames", a.frames, "timed frames per row (median)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app.add_option("--warmup", a.warmup, "frames before the timed ones, not counted")
      ->check(CLI::Range(0, 100000))
      ->capture_default_str();
  if (withSize)
    app.add_option("--size", a.size, "image side in pixels")
        ->check(CLI::Range(8, 16384))
        ->capture_default_str();
  app.add_option("--out", a.outDir, "output directory")->capture_default_str();
  app.add_flag("--quick", a.quick, "a short smoke run");
}

}  // namespace lensroom::bench
