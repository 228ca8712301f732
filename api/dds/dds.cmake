# ROS 2 message types (IDL with ROS 2's DDS names) compiled to C by Cyclone's idlc at build time.
# Generated files land in <build>/api/dds/<name>.{c,h}; code includes them as "api/dds/<name>.h".
# idlc_generate makes an INTERFACE library whose sources would be compiled again into every target
# that links it (duplicate symbols when both okrobot_robot and okrobot_sim link it), so the
# generated sources are compiled once here into the static library okrobot_dds_types.
file(GLOB_RECURSE okrobot_idl_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_LIST_DIR}/*.idl)
if(okrobot_idl_files)
  idlc_generate(TARGET okrobot_dds_idl FILES ${okrobot_idl_files} DEFAULT_EXTENSIBILITY final
    BASE_DIR ${CMAKE_CURRENT_SOURCE_DIR} INCLUDES ${CMAKE_CURRENT_LIST_DIR})
  get_target_property(okrobot_idl_outputs okrobot_dds_idl INTERFACE_SOURCES)
  list(FILTER okrobot_idl_outputs INCLUDE REGEX "\\.c$")
  add_library(okrobot_dds_types STATIC ${okrobot_idl_outputs})
  add_dependencies(okrobot_dds_types okrobot_dds_idl_generate)
  target_include_directories(okrobot_dds_types PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
  target_link_libraries(okrobot_dds_types PUBLIC okrobot_ddsc_headers)
else()
  add_library(okrobot_dds_types INTERFACE)
endif()
