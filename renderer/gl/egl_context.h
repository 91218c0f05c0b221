#pragma once
// A headless OpenGL 4.5 core context through EGL, with no display server.
//
// Platform order (LENSROOM_EGL=auto, the default): EGL device enumeration first
// (EGL_EXT_device_enumeration + EGL_PLATFORM_DEVICE_EXT, what NVIDIA's headless driver uses and
// what Mesa offers too), then Mesa's EGL_PLATFORM_SURFACELESS_MESA. LENSROOM_EGL=device or
// LENSROOM_EGL=surfaceless forces one; LENSROOM_EGL_DEVICE=N picks the N-th enumerated device.
//
// Threading: a context is current on at most one thread at a time; makeCurrent() binds it to the
// calling thread. Create, use and destroy it on the render thread that owns it.
#include <memory>
#include <stdexcept>
#include <string>

namespace lensroom::gl {

enum class EglPlatform { Auto, Device, Surfaceless };

// Reads LENSROOM_EGL; throws EglError naming the bad value.
EglPlatform eglPlatformFromEnv();

struct EglInfo {
  std::string platform;  // "device" or "surfaceless"
  std::string eglVendor;
  std::string eglVersion;
  std::string glVendor;
  std::string glRenderer;
  std::string glVersion;
  std::string glslVersion;
};

class EglError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// Points the drivers' on-disk shader caches at `dir` (created, mode 0700, when missing): Mesa's
// MESA_SHADER_CACHE_DIR and NVIDIA's __GL_SHADER_DISK_CACHE_PATH (with __GL_SHADER_DISK_CACHE=1).
// Drivers read these when the process first opens an EGL display, so call it before any context
// exists and before other threads start. Throws EglError when the folder cannot be made.
void useShaderCacheDir(const std::string& dir);

class EglContext {
 public:
  // Opens a display on `platform`, creates a 4.5 core context and makes it current on the calling
  // thread. Throws EglError saying which step failed (and with which EGL error) otherwise.
  static std::unique_ptr<EglContext> create(EglPlatform platform = eglPlatformFromEnv());

  // A context in the share group of the one current on the calling thread (same display and
  // config), not made current: another thread makes it current and builds programs that the first
  // context then uses. Throws EglError with no current context or when creation fails.
  static std::unique_ptr<EglContext> createSharingCurrent();

  ~EglContext();
  EglContext(const EglContext&) = delete;
  EglContext& operator=(const EglContext&) = delete;

  void makeCurrent();
  void releaseCurrent();
  const EglInfo& info() const { return info_; }

 private:
  EglContext() = default;
  void* display_ = nullptr;  // EGLDisplay
  void* context_ = nullptr;  // EGLContext
  EglInfo info_;
};

}  // namespace lensroom::gl
