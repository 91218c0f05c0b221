# server: sessions, users, authority, scheduling, encoding, websockets, journal.
# OpenSSL: the TLS certificate and key are checked before lws sees them (server/tls.cpp).
find_package(OpenSSL REQUIRED)
# spdlog: the server's one logger (server/log.h), Debian's build on the system fmt.
find_package(spdlog REQUIRED)
file(GLOB LENSROOM_SERVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
list(FILTER LENSROOM_SERVER_SOURCES EXCLUDE REGEX "/(main|replay_main)\\.cpp$")
# The browser viewer (web/: HTML, ES modules, CSS, SVG), embedded into the server at build time.
file(GLOB_RECURSE LENSROOM_WEB_FILES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/web/*.html
     ${PROJECT_SOURCE_DIR}/web/*.js ${PROJECT_SOURCE_DIR}/web/*.css ${PROJECT_SOURCE_DIR}/web/*.svg)
set(_web_embedded ${CMAKE_CURRENT_BINARY_DIR}/embedded_web.cpp)
string(REPLACE ";" "|" _web_files_arg "${LENSROOM_WEB_FILES}")
add_custom_command(
  OUTPUT ${_web_embedded}
  COMMAND ${CMAKE_COMMAND} -DOUT=${_web_embedded} "-DFILES=${_web_files_arg}"
          -DROOT=${PROJECT_SOURCE_DIR}/web -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_web.cmake
  DEPENDS ${LENSROOM_WEB_FILES} ${CMAKE_CURRENT_SOURCE_DIR}/embed_web.cmake
  COMMENT "Embedding the browser viewer" VERBATIM)
add_library(lensroom_server STATIC ${LENSROOM_SERVER_SOURCES} ${_web_embedded})
target_include_directories(lensroom_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lensroom_server
  PUBLIC lensroom_gl lensroom_io lensroom_protocol websockets_shared
         libjpeg-turbo::turbojpeg PNG::PNG Threads::Threads ZLIB::ZLIB OpenSSL::Crypto
         spdlog::spdlog
  PRIVATE lensroom_options fmt::fmt)
lensroom_add_tool(serve main.cpp LIBS lensroom_server)
lensroom_add_tool(replay replay_main.cpp LIBS lensroom_server)
