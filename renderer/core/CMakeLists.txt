# renderer/core: datasets, transforms, lenses, regions, presets, time, transfer functions and the
# CPU reference raycaster. No GL header may be included here.
file(GLOB LENSROOM_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp
     ${CMAKE_CURRENT_SOURCE_DIR}/io/*.cpp)
add_library(lensroom_core STATIC ${LENSROOM_CORE_SOURCES})
target_include_directories(lensroom_core PUBLIC ${PROJECT_SOURCE_DIR}
                           PRIVATE ${TEEM_INCLUDE_DIR})
target_link_libraries(lensroom_core
  PUBLIC lensroom_protocol glm::glm nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE lensroom_options lensroom_nifti gdcmMSFF PkgConfig::OIIO ${TEEM_LIBRARY}
          LibArchive::LibArchive ZLIB::ZLIB fmt::fmt)
