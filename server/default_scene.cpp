#include "server/default_scene.h"

#include "renderer/core/scene_file.h"

namespace lensroom::server {

Scene builtinScene(int grid, int viewport) {
  const nlohmann::json doc = {
      {"format", "lensroom-scene"},
      {"version", 1},
      {"description", "built-in: Shepp-Logan phantom, focus + context"},
      {"datasets", {{{"id", "head"}, {"phantom", "shepp-logan"}, {"phantom_size", grid}}}},
      {"transfer_functions",
       {{"grey", {{"preset", "mr-default"}, {"dataset", "head"}}},
        {"warm", {{"preset", "mr-brain"}, {"dataset", "head"}}}}},
      {"users",
       {{{"id", "main"},
         {"preset",
          {{"name", "focus-context"},
           {"context", "head"},
           {"context_tf", "grey"},
           {"focus_tf", "warm"}}},
         {"camera",
          {{"projection", "orthographic"},
           {"eye", {0.0, -4.0 * grid, 0.0}},
           {"target", {0.0, 0.0, 0.0}},
           {"up", {0.0, 0.0, 1.0}},
           {"ortho_height_mm", 1.2 * grid}}},
         {"viewport", {{"width", viewport}, {"height", viewport}}}}}}};
  return sceneFromJson(doc, ".");
}

}  // namespace lensroom::server
