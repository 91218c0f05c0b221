#include "client/window.h"

#include <GL/glcorearb.h>
#define GLFW_INCLUDE_NONE
#include <GLFW/glfw3.h>

#include <mutex>

namespace lensroom::client {
namespace {

const char* kImageVs = R"(#version 330 core
layout(location = 0) in vec2 aPos;  // window pixels, y down
layout(location = 1) in vec2 aUv;
uniform vec2 uSize;
out vec2 vUv;
void main() {
  vUv = aUv;
  gl_Position = vec4(aPos.x / uSize.x * 2.0 - 1.0, 1.0 - aPos.y / uSize.y * 2.0, 0.0, 1.0);
}
)";
const char* kImageFs = R"(#version 330 core
in vec2 vUv;
uniform sampler2D uImage;
out vec4 oColor;
void main() { oColor = vec4(texture(uImage, vUv).rgb, 1.0); }
)";
const char* kHudVs = R"(#version 330 core
layout(location = 0) in vec2 aPos;
layout(location = 1) in vec4 aColor;
uniform vec2 uSize;
out vec4 vColor;
void main() {
  vColor = aColor;
  gl_Position = vec4(aPos.x / uSize.x * 2.0 - 1.0, 1.0 - aPos.y / uSize.y * 2.0, 0.0, 1.0);
}
)";
const char* kHudFs = R"(#version 330 core
in vec4 vColor;
out vec4 oColor;
void main() { oColor = vColor; }
)";

unsigned compile(GLenum type, const char* src, std::string* why) {
  const GLuint s = glCreateShader(type);
  glShaderSource(s, 1, &src, nullptr);
  glCompileShader(s);
  GLint ok = 0;
  glGetShaderiv(s, GL_COMPILE_STATUS, &ok);
  if (!ok) {
    char log[1024] = {};
    glGetShaderInfoLog(s, sizeof(log), nullptr, log);
    if (why) *why = std::string("client shader: ") + log;
    glDeleteShader(s);
    return 0;
  }
  return s;
}

unsigned link(const char* vs, const char* fs, std::string* why) {
  const unsigned v = compile(GL_VERTEX_SHADER, vs, why), f = compile(GL_FRAGMENT_SHADER, fs, why);
  if (!v || !f) return 0;
  const GLuint p = glCreateProgram();
  glAttachShader(p, v);
  glAttachShader(p, f);
  glLinkProgram(p);
  glDeleteShader(v);
  glDeleteShader(f);
  GLint ok = 0;
  glGetProgramiv(p, GL_LINK_STATUS, &ok);
  if (!ok) {
    if (why) *why = "client shader program does not link";
    glDeleteProgram(p);
    return 0;
  }
  return p;
}

Window* self(GLFWwindow* w) {
  return static_cast<Window*>(glfwGetWindowUserPointer(w));
}

int currentMods(GLFWwindow* w) {
  int m = 0;
  if (glfwGetKey(w, GLFW_KEY_LEFT_SHIFT) == GLFW_PRESS ||
      glfwGetKey(w, GLFW_KEY_RIGHT_SHIFT) == GLFW_PRESS)
    m |= GLFW_MOD_SHIFT;
  if (glfwGetKey(w, GLFW_KEY_LEFT_CONTROL) == GLFW_PRESS ||
      glfwGetKey(w, GLFW_KEY_RIGHT_CONTROL) == GLFW_PRESS)
    m |= GLFW_MOD_CONTROL;
  if (glfwGetKey(w, GLFW_KEY_LEFT_ALT) == GLFW_PRESS ||
      glfwGetKey(w, GLFW_KEY_RIGHT_ALT) == GLFW_PRESS)
    m |= GLFW_MOD_ALT;
  return m;
}

}  // namespace

// The callbacks reach the Window through the GLFW user pointer; the WindowCallbacks are public
// members of a friend-less class, so these forwarders live here.
struct WindowEvents {
  static void key(GLFWwindow* w, int key, int, int action, int mods) {
    Window* win = self(w);
    if (win && win->callbacks_.key && action != GLFW_RELEASE) win->callbacks_.key(key, mods);
  }
  static void button(GLFWwindow* w, int button, int action, int mods) {
    Window* win = self(w);
    if (win && win->callbacks_.mouseButton)
      win->callbacks_.mouseButton(button, action == GLFW_PRESS, mods);
  }
  static void cursor(GLFWwindow* w, double x, double y) {
    Window* win = self(w);
    if (win && win->callbacks_.cursor) win->callbacks_.cursor(x, y, currentMods(w));
  }
  static void scroll(GLFWwindow* w, double, double dy) {
    Window* win = self(w);
    if (win && win->callbacks_.scroll) win->callbacks_.scroll(dy);
  }
};

std::unique_ptr<Window> Window::open(const WindowOptions& options, std::string* why) {
  static std::once_flag once;
  static bool glfwOk = false;
  std::call_once(once, [] {
    glfwSetErrorCallback([](int, const char*) {});
    glfwOk = glfwInit() == GLFW_TRUE;
  });
  if (!glfwOk) {
    if (why) *why = "GLFW cannot start (no display? set DISPLAY or run under xvfb-run)";
    return nullptr;
  }
  std::unique_ptr<Window> w(new Window());
  if (!w->init(options, why)) return nullptr;
  return w;
}

bool Window::init(const WindowOptions& options, std::string* why) {
  glfwDefaultWindowHints();
  glfwWindowHint(GLFW_CONTEXT_VERSION_MAJOR, 3);
  glfwWindowHint(GLFW_CONTEXT_VERSION_MINOR, 3);
  glfwWindowHint(GLFW_OPENGL_PROFILE, GLFW_OPENGL_CORE_PROFILE);
  glfwWindowHint(GLFW_OPENGL_FORWARD_COMPAT, GLFW_TRUE);
  glfwWindowHint(GLFW_VISIBLE, options.visible ? GLFW_TRUE : GLFW_FALSE);
  GLFWmonitor* monitor = nullptr;
  int w = options.width, h = options.height;
  if (options.fullscreen) {
    monitor = glfwGetPrimaryMonitor();
    if (const GLFWvidmode* mode = monitor ? glfwGetVideoMode(monitor) : nullptr) {
      w = mode->width;
      h = mode->height;
    }
  }
  window_ = glfwCreateWindow(w, h, options.title.c_str(), monitor, nullptr);
  if (!window_) {
    if (why) *why = "cannot create a GLFW window with an OpenGL 3.3 core context";
    return false;
  }
  glfwSetWindowUserPointer(window_, this);
  glfwMakeContextCurrent(window_);
  glfwSwapInterval(1);  // the display rate paces the loop where the driver supports it
  glfwSetKeyCallback(window_, WindowEvents::key);
  glfwSetMouseButtonCallback(window_, WindowEvents::button);
  glfwSetCursorPosCallback(window_, WindowEvents::cursor);
  glfwSetScrollCallback(window_, WindowEvents::scroll);
  imageProgram_ = link(kImageVs, kImageFs, why);
  hudProgram_ = link(kHudVs, kHudFs, why);
  if (!imageProgram_ || !hudProgram_) return false;
  glGenVertexArrays(1, &imageVao_);
  glGenBuffers(1, &imageVbo_);
  glBindVertexArray(imageVao_);
  glBindBuffer(GL_ARRAY_BUFFER, imageVbo_);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, 4 * sizeof(float), nullptr);
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 2, GL_FLOAT, GL_FALSE, 4 * sizeof(float),
                        reinterpret_cast<void*>(2 * sizeof(float)));
  glGenVertexArrays(1, &hudVao_);
  glGenBuffers(1, &hudVbo_);
  glBindVertexArray(hudVao_);
  glBindBuffer(GL_ARRAY_BUFFER, hudVbo_);
  glEnableVertexAttribArray(0);
  glVertexAttribPointer(0, 2, GL_FLOAT, GL_FALSE, sizeof(HudVertex), nullptr);
  glEnableVertexAttribArray(1);
  glVertexAttribPointer(1, 4, GL_FLOAT, GL_FALSE, sizeof(HudVertex),
                        reinterpret_cast<void*>(2 * sizeof(float)));
  glBindVertexArray(0);
  return true;
}

Window::~Window() {
  if (!window_) return;
  glfwMakeContextCurrent(window_);
  for (auto& [slot, t] : textures_) glDeleteTextures(1, &t.id);
  glDeleteBuffers(1, &imageVbo_);
  glDeleteBuffers(1, &hudVbo_);
  glDeleteVertexArrays(1, &imageVao_);
  glDeleteVertexArrays(1, &hudVao_);
  glDeleteProgram(imageProgram_);
  glDeleteProgram(hudProgram_);
  glfwDestroyWindow(window_);
}

void Window::pollEvents() {
  glfwPollEvents();
}
bool Window::shouldClose() const {
  return glfwWindowShouldClose(window_) == GLFW_TRUE;
}
void Window::requestClose() {
  glfwSetWindowShouldClose(window_, GLFW_TRUE);
}
void Window::setTitle(const std::string& title) {
  glfwSetWindowTitle(window_, title.c_str());
}

int Window::width() const {
  int w = 0, h = 0;
  glfwGetFramebufferSize(window_, &w, &h);
  return w;
}
int Window::height() const {
  int w = 0, h = 0;
  glfwGetFramebufferSize(window_, &w, &h);
  return h;
}

void Window::beginFrame() {
  glfwMakeContextCurrent(window_);
  glViewport(0, 0, width(), height());
  glDisable(GL_DEPTH_TEST);
  glClearColor(0.08f, 0.08f, 0.09f, 1.0f);
  glClear(GL_COLOR_BUFFER_BIT);
}

void Window::drawImage(int slot, const DecodedImage& image, std::uint64_t version, float x, float y,
                       float w, float h) {
  if (image.width <= 0 || image.height <= 0 ||
      image.rgba.size() != static_cast<std::size_t>(image.width) * image.height * 4) {
    return;
  }
  Texture& t = textures_[slot];
  if (t.id == 0) glGenTextures(1, &t.id);
  glActiveTexture(GL_TEXTURE0);
  glBindTexture(GL_TEXTURE_2D, t.id);
  if (t.version != version || t.w != image.width || t.h != image.height) {
    glPixelStorei(GL_UNPACK_ALIGNMENT, 1);
    if (t.w != image.width || t.h != image.height) {
      glTexImage2D(GL_TEXTURE_2D, 0, GL_RGBA8, image.width, image.height, 0, GL_RGBA,
                   GL_UNSIGNED_BYTE, image.rgba.data());
    } else {
      glTexSubImage2D(GL_TEXTURE_2D, 0, 0, 0, image.width, image.height, GL_RGBA, GL_UNSIGNED_BYTE,
                      image.rgba.data());
    }
    t.w = image.width;
    t.h = image.height;
    t.version = version;
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
  }
  const bool oneToOne = static_cast<int>(w) == image.width && static_cast<int>(h) == image.height;
  const GLint filter = oneToOne ? GL_NEAREST : GL_LINEAR;
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MIN_FILTER, filter);
  glTexParameteri(GL_TEXTURE_2D, GL_TEXTURE_MAG_FILTER, filter);
  // Texture row 0 is the image's top row: v = 0 at the rectangle's top.
  const float quad[] = {x, y, 0, 0, x + w, y,     1, 0, x + w, y + h, 1, 1,
                        x, y, 0, 0, x + w, y + h, 1, 1, x,     y + h, 0, 1};
  glUseProgram(imageProgram_);
  glUniform2f(glGetUniformLocation(imageProgram_, "uSize"), static_cast<float>(width()),
              static_cast<float>(height()));
  glUniform1i(glGetUniformLocation(imageProgram_, "uImage"), 0);
  glBindVertexArray(imageVao_);
  glBindBuffer(GL_ARRAY_BUFFER, imageVbo_);
  glBufferData(GL_ARRAY_BUFFER, sizeof(quad), quad, GL_STREAM_DRAW);
  glDisable(GL_BLEND);
  glDrawArrays(GL_TRIANGLES, 0, 6);
}

void Window::drawTriangles(const std::vector<HudVertex>& vertices) {
  if (vertices.empty()) return;
  glUseProgram(hudProgram_);
  glUniform2f(glGetUniformLocation(hudProgram_, "uSize"), static_cast<float>(width()),
              static_cast<float>(height()));
  glBindVertexArray(hudVao_);
  glBindBuffer(GL_ARRAY_BUFFER, hudVbo_);
  glBufferData(GL_ARRAY_BUFFER, static_cast<GLsizeiptr>(vertices.size() * sizeof(HudVertex)),
               vertices.data(), GL_STREAM_DRAW);
  glEnable(GL_BLEND);
  glBlendFunc(GL_SRC_ALPHA, GL_ONE_MINUS_SRC_ALPHA);
  glDrawArrays(GL_TRIANGLES, 0, static_cast<GLsizei>(vertices.size()));
  glDisable(GL_BLEND);
}

std::vector<std::uint8_t> Window::readPixels() const {
  const int w = width(), h = height();
  std::vector<std::uint8_t> px(static_cast<std::size_t>(w) * h * 4);
  glPixelStorei(GL_PACK_ALIGNMENT, 1);
  glReadBuffer(GL_BACK);
  glReadPixels(0, 0, w, h, GL_RGBA, GL_UNSIGNED_BYTE, px.data());
  // GL's rows run bottom up.
  std::vector<std::uint8_t> out(px.size());
  const std::size_t row = static_cast<std::size_t>(w) * 4;
  for (int r = 0; r < h; ++r) {
    std::copy_n(px.begin() + static_cast<long>(row * static_cast<std::size_t>(h - 1 - r)), row,
                out.begin() + static_cast<long>(row * static_cast<std::size_t>(r)));
  }
  return out;
}

void Window::endFrame() {
  glfwSwapBuffers(window_);
}

}  // namespace lensroom::client
