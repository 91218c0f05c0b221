#include "renderer/gl/egl_context.h"

#include <EGL/egl.h>
#include <EGL/eglext.h>
#include <GL/glcorearb.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <vector>

#include <fmt/core.h>

namespace lensroom::gl {
namespace {

std::string eglErrorName(EGLint e) {
  switch (e) {
    case EGL_SUCCESS:
      return "EGL_SUCCESS";
    case EGL_NOT_INITIALIZED:
      return "EGL_NOT_INITIALIZED";
    case EGL_BAD_ACCESS:
      return "EGL_BAD_ACCESS";
    case EGL_BAD_ALLOC:
      return "EGL_BAD_ALLOC";
    case EGL_BAD_ATTRIBUTE:
      return "EGL_BAD_ATTRIBUTE";
    case EGL_BAD_CONFIG:
      return "EGL_BAD_CONFIG";
    case EGL_BAD_CONTEXT:
      return "EGL_BAD_CONTEXT";
    case EGL_BAD_DISPLAY:
      return "EGL_BAD_DISPLAY";
    case EGL_BAD_MATCH:
      return "EGL_BAD_MATCH";
    case EGL_BAD_PARAMETER:
      return "EGL_BAD_PARAMETER";
    case EGL_BAD_SURFACE:
      return "EGL_BAD_SURFACE";
    default:
      return fmt::format("EGL error 0x{:x}", e);
  }
}

[[noreturn]] void fail(const std::string& what) {
  throw EglError(fmt::format("EGL: {} failed ({})", what, eglErrorName(eglGetError())));
}

bool hasExtension(const char* list, const char* name) {
  if (list == nullptr) return false;
  const std::size_t n = std::strlen(name);
  for (const char* p = list; (p = std::strstr(p, name)) != nullptr; p += n) {
    if ((p == list || p[-1] == ' ') && (p[n] == ' ' || p[n] == '\0')) return true;
  }
  return false;
}

// The n-th device that initialises, or EGL_NO_DISPLAY.
EGLDisplay openDeviceDisplay(int wanted, std::string& why) {
  const char* clientExt = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!hasExtension(clientExt, "EGL_EXT_device_enumeration") ||
      !hasExtension(clientExt, "EGL_EXT_platform_device")) {
    why = "EGL_EXT_device_enumeration/EGL_EXT_platform_device not offered";
    return EGL_NO_DISPLAY;
  }
  auto queryDevices =
      reinterpret_cast<PFNEGLQUERYDEVICESEXTPROC>(eglGetProcAddress("eglQueryDevicesEXT"));
  auto getPlatformDisplay = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
      eglGetProcAddress("eglGetPlatformDisplayEXT"));
  if (queryDevices == nullptr || getPlatformDisplay == nullptr) {
    why = "eglQueryDevicesEXT not found";
    return EGL_NO_DISPLAY;
  }
  EGLint count = 0;
  if (!queryDevices(0, nullptr, &count) || count <= 0) {
    why = "no EGL devices";
    return EGL_NO_DISPLAY;
  }
  std::vector<EGLDeviceEXT> devices(static_cast<std::size_t>(count));
  queryDevices(count, devices.data(), &count);
  int usable = 0;
  for (EGLDeviceEXT dev : devices) {
    EGLDisplay dpy = getPlatformDisplay(EGL_PLATFORM_DEVICE_EXT, dev, nullptr);
    EGLint major = 0, minor = 0;
    if (dpy == EGL_NO_DISPLAY || !eglInitialize(dpy, &major, &minor)) continue;
    if (usable++ == wanted) return dpy;
    eglTerminate(dpy);
  }
  why = fmt::format("{} EGL devices, none usable at index {}", count, wanted);
  return EGL_NO_DISPLAY;
}

EGLDisplay openSurfacelessDisplay(std::string& why) {
  const char* clientExt = eglQueryString(EGL_NO_DISPLAY, EGL_EXTENSIONS);
  if (!hasExtension(clientExt, "EGL_MESA_platform_surfaceless")) {
    why = "EGL_MESA_platform_surfaceless not offered";
    return EGL_NO_DISPLAY;
  }
  auto getPlatformDisplay = reinterpret_cast<PFNEGLGETPLATFORMDISPLAYEXTPROC>(
      eglGetProcAddress("eglGetPlatformDisplayEXT"));
  EGLDisplay dpy = getPlatformDisplay != nullptr ? getPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA,
                                                                      EGL_DEFAULT_DISPLAY, nullptr)
                                                 : EGL_NO_DISPLAY;
  EGLint major = 0, minor = 0;
  if (dpy == EGL_NO_DISPLAY || !eglInitialize(dpy, &major, &minor)) {
    why = "surfaceless display did not initialise (" + eglErrorName(eglGetError()) + ")";
    return EGL_NO_DISPLAY;
  }
  return dpy;
}

}  // namespace

void useShaderCacheDir(const std::string& dir) {
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec || !std::filesystem::is_directory(dir))
    throw EglError(
        fmt::format("shader cache directory {}: cannot create it ({})", dir, ec.message()));
  std::filesystem::permissions(dir, std::filesystem::perms::owner_all,
                               std::filesystem::perm_options::replace, ec);
  ::setenv("MESA_SHADER_CACHE_DIR", dir.c_str(), 1);
  ::setenv("__GL_SHADER_DISK_CACHE_PATH", dir.c_str(), 1);
  ::setenv("__GL_SHADER_DISK_CACHE", "1", 1);
}

EglPlatform eglPlatformFromEnv() {
  const char* v = std::getenv("LENSROOM_EGL");
  if (v == nullptr || *v == '\0' || std::strcmp(v, "auto") == 0) return EglPlatform::Auto;
  if (std::strcmp(v, "device") == 0) return EglPlatform::Device;
  if (std::strcmp(v, "surfaceless") == 0) return EglPlatform::Surfaceless;
  throw EglError(fmt::format("LENSROOM_EGL={}: expected auto, device or surfaceless", v));
}

std::unique_ptr<EglContext> EglContext::create(EglPlatform platform) {
  int deviceIndex = 0;
  if (const char* d = std::getenv("LENSROOM_EGL_DEVICE")) deviceIndex = std::atoi(d);

  std::string whyDevice, whySurfaceless;
  EGLDisplay dpy = EGL_NO_DISPLAY;
  std::string used;
  if (platform != EglPlatform::Surfaceless) {
    dpy = openDeviceDisplay(deviceIndex, whyDevice);
    used = "device";
  }
  if (dpy == EGL_NO_DISPLAY && platform != EglPlatform::Device) {
    dpy = openSurfacelessDisplay(whySurfaceless);
    used = "surfaceless";
  }
  if (dpy == EGL_NO_DISPLAY) {
    throw EglError(fmt::format("EGL: no headless display (device: {}; surfaceless: {})",
                               whyDevice.empty() ? "not tried" : whyDevice,
                               whySurfaceless.empty() ? "not tried" : whySurfaceless));
  }

  std::unique_ptr<EglContext> ctx(new EglContext());
  ctx->display_ = dpy;
  ctx->info_.platform = used;

  if (!eglBindAPI(EGL_OPENGL_API)) fail("eglBindAPI(EGL_OPENGL_API)");
  const char* dpyExt = eglQueryString(dpy, EGL_EXTENSIONS);
  if (!hasExtension(dpyExt, "EGL_KHR_surfaceless_context")) {
    throw EglError("EGL: display lacks EGL_KHR_surfaceless_context (needed to render to FBOs)");
  }
  // Rendering goes to framebuffer objects; the config only has to support desktop GL.
  const EGLint configAttribs[] = {EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT, EGL_SURFACE_TYPE,
                                  EGL_PBUFFER_BIT, EGL_NONE};
  EGLConfig config = nullptr;
  EGLint numConfigs = 0;
  if (!eglChooseConfig(dpy, configAttribs, &config, 1, &numConfigs) || numConfigs < 1) {
    if (!hasExtension(dpyExt, "EGL_KHR_no_config_context")) fail("eglChooseConfig");
    config = EGL_NO_CONFIG_KHR;
  }
  const EGLint contextAttribs[] = {EGL_CONTEXT_MAJOR_VERSION,
                                   4,
                                   EGL_CONTEXT_MINOR_VERSION,
                                   5,
                                   EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                   EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                   EGL_NONE};
  EGLContext context = eglCreateContext(dpy, config, EGL_NO_CONTEXT, contextAttribs);
  if (context == EGL_NO_CONTEXT) fail("eglCreateContext(OpenGL 4.5 core)");
  ctx->context_ = context;
  ctx->makeCurrent();

  auto str = [](const char* s) { return std::string(s != nullptr ? s : "?"); };
  auto glstr = [&](GLenum e) { return str(reinterpret_cast<const char*>(glGetString(e))); };
  ctx->info_.eglVendor = str(eglQueryString(dpy, EGL_VENDOR));
  ctx->info_.eglVersion = str(eglQueryString(dpy, EGL_VERSION));
  ctx->info_.glVendor = glstr(GL_VENDOR);
  ctx->info_.glRenderer = glstr(GL_RENDERER);
  ctx->info_.glVersion = glstr(GL_VERSION);
  ctx->info_.glslVersion = glstr(GL_SHADING_LANGUAGE_VERSION);
  return ctx;
}

std::unique_ptr<EglContext> EglContext::createSharingCurrent() {
  EGLDisplay dpy = eglGetCurrentDisplay();
  EGLContext share = eglGetCurrentContext();
  if (dpy == EGL_NO_DISPLAY || share == EGL_NO_CONTEXT)
    throw EglError("EGL: no current context to share with");
  EGLint configId = 0;
  eglQueryContext(dpy, share, EGL_CONFIG_ID, &configId);
  EGLConfig config = EGL_NO_CONFIG_KHR;
  if (configId != 0) {
    const EGLint attribs[] = {EGL_CONFIG_ID, configId, EGL_NONE};
    EGLint n = 0;
    if (!eglChooseConfig(dpy, attribs, &config, 1, &n) || n < 1)
      fail("eglChooseConfig(EGL_CONFIG_ID)");
  }
  const EGLint contextAttribs[] = {EGL_CONTEXT_MAJOR_VERSION,
                                   4,
                                   EGL_CONTEXT_MINOR_VERSION,
                                   5,
                                   EGL_CONTEXT_OPENGL_PROFILE_MASK,
                                   EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT,
                                   EGL_NONE};
  if (!eglBindAPI(EGL_OPENGL_API)) fail("eglBindAPI(EGL_OPENGL_API)");
  EGLContext context = eglCreateContext(dpy, config, share, contextAttribs);
  if (context == EGL_NO_CONTEXT) fail("eglCreateContext(shared, OpenGL 4.5 core)");
  std::unique_ptr<EglContext> ctx(new EglContext());
  ctx->display_ = dpy;
  ctx->context_ = context;
  ctx->info_.platform = "shared";
  return ctx;
}

EglContext::~EglContext() {
  if (display_ == nullptr) return;
  eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
  if (context_ != nullptr) eglDestroyContext(display_, context_);
  // No eglTerminate: an EGLDisplay is shared by every context of the process (per device) and
  // is not reference counted, so terminating it would break the other render threads.
  eglReleaseThread();
}

void EglContext::makeCurrent() {
  if (!eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, context_)) fail("eglMakeCurrent");
}

void EglContext::releaseCurrent() {
  eglMakeCurrent(display_, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
}

}  // namespace lensroom::gl
