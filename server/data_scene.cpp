#include "server/data_scene.h"

#include <fstream>
#include <map>
#include <stdexcept>

#include "renderer/core/auto_scene.h"
#include "renderer/core/io/label_table_file.h"
#include "renderer/core/transform_io.h"

namespace lensroom::server {
namespace fs = std::filesystem;
namespace {

bool isUrl(const std::string& p) {
  return p.find("://") != std::string::npos;
}

std::string absolutePath(const std::string& p) {
  return isUrl(p) ? p : fs::absolute(p).lexically_normal().string();
}

}  // namespace

DataScene sceneFromData(const DataSceneArgs& args, const DatasetLoader& loader) {
  if (args.paths.empty()) throw std::invalid_argument("no dataset given (PATH...)");
  if (!args.focus.empty() && args.paths.size() > 1) {
    throw std::invalid_argument("--focus " + args.focus + " and a second PATH " + args.paths[1] +
                                ": give the focus once");
  }
  struct Entry {
    std::string given;
    AutoDataset d;
    LoadedDataset loaded;
  };
  std::vector<Entry> entries;
  std::vector<std::string> ids;
  auto add = [&](const std::string& path, AutoRole role) {
    Entry e;
    e.given = path;
    e.d.id = autoDatasetId(path, ids);
    ids.push_back(e.d.id);
    e.d.path = absolutePath(path);
    e.d.role = role;
    entries.push_back(std::move(e));
  };
  for (std::size_t i = 0; i < args.paths.size(); ++i) {
    add(args.paths[i], i == 0 ? AutoRole::Context : i == 1 ? AutoRole::Focus : AutoRole::Extra);
  }
  if (!args.focus.empty()) add(args.focus, AutoRole::Focus);
  if (!args.labels.empty()) add(args.labels, AutoRole::Labels);

  for (const std::string& r : args.registrations) {
    const auto eq = r.find('=');
    if (eq == std::string::npos || eq == 0 || eq + 1 == r.size()) {
      throw std::invalid_argument("--registration " + r + ": expected DATASET=FILE");
    }
    const std::string name = r.substr(0, eq), file = r.substr(eq + 1);
    Entry* target = nullptr;
    for (std::size_t i = 0; i < entries.size(); ++i) {
      Entry& e = entries[i];
      if (e.d.id == name || e.given == name || std::to_string(i + 1) == name) target = &e;
    }
    if (!target) {
      std::string list;
      for (const auto& e : entries) list += (list.empty() ? "" : ", ") + e.d.id;
      throw std::invalid_argument("--registration " + r + ": no dataset " + name +
                                  " (datasets: " + list + ", or their number 1.." +
                                  std::to_string(entries.size()) + ")");
    }
    if (!target->d.registration.empty()) {
      throw std::invalid_argument("--registration " + r + ": " + target->d.id +
                                  " has a registration already");
    }
    target->d.registrationMatrix = loadTransform(file);
    target->d.registration = absolutePath(file);
  }

  for (Entry& e : entries) {
    e.loaded = loader(e.d.path, LoadOptions{});
    if (e.loaded.frames.empty()) throw LoadError(e.d.path + ": the file holds no volume");
    e.d.volume = &e.loaded.frames.front();
    e.d.study = e.loaded.study;
    e.d.format = guessFormat(e.d.path);
    e.d.hasLabelTable =
        e.loaded.labels || (!isUrl(e.d.path) && !labelFilesBeside(e.d.path).empty());
  }
  std::vector<AutoDataset> datasets;
  for (const Entry& e : entries) datasets.push_back(e.d);
  AutoScene built = autoSceneDocument(datasets);
  // The scene reader loads each dataset again from the frames loaded above.
  std::map<std::string, LoadedDataset> loaded;
  for (Entry& e : entries) loaded[e.d.path] = std::move(e.loaded);
  DataScene out;
  out.scene = sceneFromJson(built.document, fs::current_path(),
                            [&](const fs::path& path, const LoadOptions& options) {
                              auto it = loaded.find(path.string());
                              if (it == loaded.end()) return loader(path, options);
                              LoadedDataset d = std::move(it->second);
                              loaded.erase(it);
                              return d;
                            });
  out.document = std::move(built.document);
  out.notes = std::move(built.notes);
  return out;
}

void writeSceneDocument(const fs::path& file, nlohmann::json document) {
  const fs::path dir = fs::absolute(file).parent_path();
  for (auto& d : document["datasets"]) {
    for (const char* member : {"path", "registration"}) {
      auto p = d.find(member);
      if (p != d.end() && p->is_string() && !isUrl(p->get_ref<const std::string&>())) {
        *p = fs::path(p->get_ref<const std::string&>()).lexically_relative(dir).string();
      }
    }
  }
  std::ofstream out(file);
  out << document.dump(2) << "\n";
  if (!out) throw std::runtime_error(file.string() + ": cannot write the scene");
}

}  // namespace lensroom::server
