// lensroom-serve: the render server (`./lensroom serve --help`).
#include <unistd.h>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <string>

#include <fmt/format.h>

#include "protocol/cli.h"
#include "protocol/version.h"
#include "renderer/core/scene_file.h"
#include "server/config.h"
#include "server/data_scene.h"
#include "server/default_scene.h"
#include "server/durable.h"
#include "server/log.h"
#include "server/server.h"
#include "server/startup.h"
#include "server/tls.h"

namespace fs = std::filesystem;
using namespace lensroom;

namespace {

const char* kAbout =
    "Serves one Lensroom session over WebSocket (protocol v1, protocol/README.md).";

const char* kFooter =
    R"(Users without a token (or token_sha256) in the config get a generated one, printed at start;
configured tokens are never printed. Audit lines (connects, authentication, refusals, control and
lock changes) go to stderr. The same port serves the browser viewer at / and GET /healthz,
/readyz and /metrics (docs/operations.md). Stop with Ctrl-C, SIGTERM or SIGHUP: the journal is
synced and a snapshot written.

Exit status: 0; 1 on an error (it names it); 2 on a bad command line.)";

// The source tree: LENSROOM_SOURCE_DIR, else three levels above build/<preset>/bin/.
fs::path sourceRoot() {
  if (const char* e = std::getenv("LENSROOM_SOURCE_DIR")) return e;
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) return exe.parent_path().parent_path().parent_path().parent_path();
  return fs::current_path();
}

}  // namespace

int main(int argc, char** argv) {
  std::string configPath, scenePath, rendererName, stillCodec, logLevel = "info", writeScene;
  server::DataSceneArgs data;
  bool warmCache = false;
  int portValue = 0;
  CLI::App app{kAbout, "lensroom-serve"};
  cli::addVersion(app);
  app.add_option(
      "--config", configPath,
      "server configuration (JSON; deploy/lensroom.example.json documents it). Without it: "
      "127.0.0.1:8610, users radiologist, surgeon and observer");
  CLI::Option* port =
      app.add_option("--port", portValue, "listen port (overrides the config; 0 picks a free port)")
          ->check(CLI::Range(0, 65535));
  app.add_option(
      "--scene", scenePath,
      "scene file to serve (overrides the config). Default: scenes/default.json of the source tree "
      "when it exists, else a built-in Shepp-Logan phantom scene");
  app.add_option("PATH", data.paths,
                 "serve these datasets instead of a scene file (README \"Your own data\"): the "
                 "first as the context, the second as the focus; transfer functions by modality, "
                 "the camera framing them all. NIfTI, DICOM directory, NRRD, .inv3, dicomweb://");
  app.add_option("--focus", data.focus, "the focus dataset (instead of a second PATH)");
  app.add_option("--labels", data.labels,
                 "a label map (its colour table and names from the files beside it); the focus "
                 "when no focus is given");
  app.add_option("--registration", data.registrations,
                 "DATASET=FILE: a registration (JSON 4x4 or ITK .tfm/.txt) for a dataset named by "
                 "its id, its PATH or its number 1..n; may be repeated")
      ->expected(1)  // one value each time: a PATH after it stays a PATH
      ->allow_extra_args(false)
      ->multi_option_policy(CLI::MultiOptionPolicy::TakeAll);
  app.add_option("--write-scene", writeScene,
                 "save the scene built from PATH... as a scene file for editing, then serve it");
  app.add_option("--renderer", rendererName,
                 "gl (default; falls back to cpu without EGL) or cpu (the reference raycaster)")
      ->check(CLI::IsMember({"gl", "cpu"}));
  app.add_option("--still-codec", stillCodec,
                 "full-quality frames as jpeg (the interactive settings), jpeg100 (quality 100, "
                 "4:4:4) or png (lossless); overrides the config's frames.still_codec")
      ->check(CLI::IsMember({"jpeg", "jpeg100", "png"}));
  app.add_option("--log-level", logLevel,
                 "trace, debug, info (default), warn, error, critical or off: the lines on stderr "
                 "(audit lines are info; libwebsockets' notices come from debug)")
      ->check(
          CLI::IsMember({"trace", "debug", "info", "warn", "warning", "error", "critical", "off"}));
  app.add_flag(
      "--warm-shader-cache", warmCache,
      "build the GL shader variants the session's views and presets can reach into the config's "
      "shader_cache_dir (a container image's build step), then exit");
  app.footer(kFooter);
  if (const auto rc = cli::parse(app, argc, argv)) return *rc;
  const bool fromData = !data.paths.empty() || !data.focus.empty() || !data.labels.empty();
  if (!fromData && (!data.registrations.empty() || !writeScene.empty())) {
    std::cerr << "lensroom-serve: --registration and --write-scene need PATH...\n";
    return cli::kUsage;
  }
  if (fromData && !scenePath.empty()) {
    std::cerr << "lensroom-serve: give either --scene or PATH..., not both\n";
    return cli::kUsage;
  }
  spdlog::level::level_enum level = spdlog::level::info;
  server::parseLogLevel(logLevel, &level);
  server::setLogLevel(level);
  try {
    server::ServerConfig config;
    if (!configPath.empty()) config = server::loadConfigFile(configPath);
    if (port->count() > 0) config.port = portValue;
    if (!scenePath.empty()) config.scene = scenePath;
    if (!rendererName.empty()) config.renderer = rendererName;
    if (!stillCodec.empty()) server::parseStillCodec(stillCodec, &config.stillCodec);
    server::completeUsers(config, std::cout);

    // The port opens at once: while the session is prepared it answers /healthz, and /readyz
    // says what is being done (server/startup.h).
    std::unique_ptr<server::StartupListener> starting;
    if (!warmCache) {
      server::checkTlsFiles(config);
      starting = std::make_unique<server::StartupListener>(config);
      config.port = starting->port();  // the RenderServer takes the same port over
      std::cout << "starting on port " << starting->port() << " (GET /readyz: not ready yet)"
                << std::endl;
    }
    auto status = [&](const std::string& s) {
      server::logger().info("{}", s);
      if (starting) starting->setStatus(s);
    };

    Scene scene;
    fs::path sceneFile = fromData ? fs::path() : fs::path(config.scene);
    if (!fromData && sceneFile.empty() && fs::exists(sourceRoot() / "scenes/default.json")) {
      sceneFile = sourceRoot() / "scenes/default.json";
    }
    // Each dataset's load is announced, and its time logged when it is in.
    const DatasetLoader budgeted = server::budgetedDatasetLoader(config);
    int n = 0;
    const DatasetLoader announced = [&](const fs::path& path, const LoadOptions& options) {
      const std::string what = "dataset " + std::to_string(++n) + ": " + path.filename().string();
      status("loading " + what);
      const auto t0 = std::chrono::steady_clock::now();
      // A large series says how far it is, in the log and in /readyz.
      LoadOptions o = options;
      o.progress = [&](const std::string& line) { status("loading " + what + ": " + line); };
      LoadedDataset v = budgeted(path, o);
      status(fmt::format(
          "loaded {} in {:.1f} s", what,
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()));
      return v;
    };
    if (fromData) {
      server::DataScene built = server::sceneFromData(data, announced);
      std::cout << "scene: built from the data\n";
      for (const auto& note : built.notes) std::cout << "  " << note << "\n";
      if (!writeScene.empty()) {
        server::writeSceneDocument(writeScene, built.document);
        std::cout << "wrote the scene to " << writeScene << std::endl;
      }
      scene = std::move(built.scene);
    } else if (sceneFile.empty()) {
      std::cout << "scene: built-in Shepp-Logan phantom\n";
      scene = server::builtinScene();
    } else {
      std::cout << "scene: " << sceneFile.string() << std::endl;
      scene = loadSceneFile(sceneFile, announced);
    }
    server::checkMemoryBudget(config, scene);  // before a journal is opened for it
    if (warmCache) return server::warmShaderCache(config, std::move(scene), std::cout);
    // Signals are taken by sigwait below, never by a handler on some other thread.
    sigset_t set;
    sigemptyset(&set);
    sigaddset(&set, SIGINT);
    sigaddset(&set, SIGTERM);
    sigaddset(&set, SIGHUP);
    pthread_sigmask(SIG_BLOCK, &set, nullptr);
    std::signal(SIGPIPE, SIG_IGN);

    // With a journal directory the session is durable: recovered from it when it holds one
    // (README "Journal and replay").
    std::unique_ptr<server::DurableJournal> journal;
    std::unique_ptr<server::RenderServer> owned;
    if (!config.journalDir.empty()) {
      status("opening the journal " + config.journalDir);
      journal = server::DurableJournal::open(
          config, std::move(scene),
          fs::absolute(sceneFile.empty() ? fs::current_path() : sceneFile.parent_path()),
          std::cout);
      owned = std::make_unique<server::RenderServer>(
          config, journal->takeSession(), journal->resumeTimeUs(),
          server::rendererFactoryFor(config), journal->observer());
    } else {
      owned = std::make_unique<server::RenderServer>(config, std::move(scene),
                                                     server::rendererFactoryFor(config));
    }
    server::RenderServer& srv = *owned;
    if (starting) starting->close();
    srv.start();
    std::cout << "lensroom-serve " << protocol::projectVersion() << ": protocol "
              << protocol::kProtocolVersion << ", " << (config.tlsCert.empty() ? "ws" : "wss")
              << "://" << config.listenAddress << ":" << srv.port() << "/ (renderer "
              << config.renderer << ")" << std::endl;
    if (config.webViewer) {
      // The browser viewer on the same port; the token goes in the fragment, never to a server.
      std::cout << "browser viewer: " << (config.tlsCert.empty() ? "http" : "https") << "://"
                << config.listenAddress << ":" << srv.port() << "/#token=TOKEN" << std::endl;
    }
    int sig = 0;
    sigwait(&set, &sig);
    std::cout << "stopping (signal " << sig << ")" << std::endl;
    srv.stop();
    if (journal) srv.inspect([&](const server::Session& s) { journal->writeSnapshot(s); });
    return cli::kOk;
  } catch (const std::exception& e) {
    std::cerr << "lensroom-serve: " << e.what() << "\n";
    return cli::kFailure;
  }
}
