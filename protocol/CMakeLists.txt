# protocol: messages, JSON, validation. No GL, no sockets. Also the programs' shared command line
# (cli.h: CLI11, --version, exit codes), next to the version it prints.
file(GLOB LENSROOM_PROTOCOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_library(lensroom_protocol STATIC ${LENSROOM_PROTOCOL_SOURCES})
target_include_directories(lensroom_protocol PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(lensroom_protocol PUBLIC nlohmann_json::nlohmann_json glm::glm CLI11::CLI11
                      PRIVATE lensroom_options)
target_compile_definitions(lensroom_protocol PRIVATE LENSROOM_VERSION="${PROJECT_VERSION}")
