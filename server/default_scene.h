#pragma once
// The scene the server falls back to when no scene file is given and scenes/default.json does not
// exist: a Shepp-Logan head phantom with a focus + context probe lens. Also the scene of the
// server's end-to-end tests (at a tiny grid).
#include "renderer/core/scene.h"

namespace lensroom::server {

// `grid`: phantom voxels per axis; `viewport`: the user's image side in pixels.
Scene builtinScene(int grid = 64, int viewport = 256);

}  // namespace lensroom::server
