#pragma once
// The GLFW window (OpenGL 3.3 core): decoded frames as textures on quads, the HUD as coloured
// triangles, and GLFW's events handed to callbacks. Everything on the thread that opened it.
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "client/hud.h"
#include "client/jpeg_decoder.h"

struct GLFWwindow;

namespace lensroom::client {

struct WindowEvents;

struct WindowOptions {
  int width = 800, height = 600;
  bool fullscreen = false;  // on the primary monitor at its mode
  bool visible = true;
  std::string title = "Lensroom";
};

struct WindowCallbacks {
  std::function<void(int key, int mods)> key;  // presses and repeats
  std::function<void(int button, bool pressed, int mods)> mouseButton;
  std::function<void(double x, double y, int mods)> cursor;
  std::function<void(double dy)> scroll;
};

class Window {
 public:
  // Initialises GLFW when needed; nothing (and *why) without a display or a GL 3.3 context.
  static std::unique_ptr<Window> open(const WindowOptions& options, std::string* why = nullptr);
  ~Window();
  Window(const Window&) = delete;
  Window& operator=(const Window&) = delete;

  void setCallbacks(WindowCallbacks cb) { callbacks_ = std::move(cb); }
  void pollEvents();
  bool shouldClose() const;
  void requestClose();
  void setTitle(const std::string& title);
  // The framebuffer size in pixels.
  int width() const;
  int height() const;

  void beginFrame();  // viewport to the framebuffer, cleared dark grey
  // Draws `image` into the pixel rectangle (origin top left); `slot` caches its texture, uploaded
  // again only when `version` changes. Nearest filtering when drawn 1:1, linear when scaled.
  void drawImage(int slot, const DecodedImage& image, std::uint64_t version, float x, float y,
                 float w, float h);
  void drawTriangles(const std::vector<HudVertex>& vertices);
  // The back buffer as RGBA rows from the top (call before endFrame).
  std::vector<std::uint8_t> readPixels() const;
  void endFrame();  // swaps

  GLFWwindow* handle() const { return window_; }

 private:
  friend struct WindowEvents;
  Window() = default;
  bool init(const WindowOptions& options, std::string* why);

  struct Texture {
    unsigned id = 0;
    int w = 0, h = 0;
    std::uint64_t version = ~0ull;
  };
  GLFWwindow* window_ = nullptr;
  WindowCallbacks callbacks_;
  unsigned imageProgram_ = 0, hudProgram_ = 0;
  unsigned imageVao_ = 0, imageVbo_ = 0, hudVao_ = 0, hudVbo_ = 0;
  std::map<int, Texture> textures_;
};

}  // namespace lensroom::client
