// lensroom compare A B: PSNR, RMSE and max abs difference per channel, from the metrics module.
#include <fmt/core.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "protocol/cli.h"
#include "renderer/core/image.h"
#include "renderer/core/io/image_file.h"

using namespace lensroom;

namespace {
nlohmann::json toJson(const ChannelMetrics& m) {
  // JSON has no infinity: identical images report psnr null.
  return {{"rmse", m.rmse},
          {"psnr", std::isfinite(m.psnr) ? nlohmann::json(m.psnr) : nlohmann::json(nullptr)},
          {"max_abs", m.maxAbs}};
}
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Compare two images: PSNR, RMSE, max abs difference, per channel",
               "lensroom-compare"};
  cli::addVersion(app);
  std::string a, b, diff;
  bool json = false;
  app.add_option("A", a, "first image")->required();
  app.add_option("B", b, "second image")->required();
  app.add_option("--diff", diff, "write |A-B| x8 to this image");
  app.add_flag("--json", json, "print one JSON object");
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
  try {
    const Image ia = readImage(a), ib = readImage(b);
    const ImageMetrics m = compareImages(ia, ib);
    if (!diff.empty()) writeImage(diff, differenceImage(ia, ib));
    if (json) {
      nlohmann::json j = {{"width", ia.width},         {"height", ia.height},
                          {"rgb", toJson(m.rgb)},      {"r", toJson(m.channel[0])},
                          {"g", toJson(m.channel[1])}, {"b", toJson(m.channel[2])},
                          {"a", toJson(m.channel[3])}, {"differing_pixels", m.differingPixels}};
      fmt::print("{}\n", j.dump(2));
    } else {
      const char* names[] = {"R", "G", "B", "A"};
      fmt::print("{}x{}, {} pixels differ\n", ia.width, ia.height, m.differingPixels);
      fmt::print("{:>4} {:>10} {:>10} {:>8}\n", "", "PSNR dB", "RMSE", "max");
      fmt::print("{:>4} {:>10.3f} {:>10.4f} {:>8}\n", "RGB", m.rgb.psnr, m.rgb.rmse, m.rgb.maxAbs);
      for (int c = 0; c < 4; ++c) {
        fmt::print("{:>4} {:>10.3f} {:>10.4f} {:>8}\n", names[c], m.channel[c].psnr,
                   m.channel[c].rmse, m.channel[c].maxAbs);
      }
    }
  } catch (const std::exception& e) {
    fmt::print(stderr, "lensroom compare: {}\n", e.what());
    return cli::kFailure;
  }
  return cli::kOk;
}
