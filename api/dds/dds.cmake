# ROS 2 message types (IDL with ROS 2's DDS names) compiled to C by Cyclone's idlc.
file(GLOB_RECURSE okrobot_idl_files CONFIGURE_DEPENDS ${CMAKE_CURRENT_LIST_DIR}/*.idl)
if(okrobot_idl_files)
  idlc_generate(TARGET okrobot_dds_types FILES ${okrobot_idl_files} DEFAULT_EXTENSIBILITY final)
else()
  add_library(okrobot_dds_types INTERFACE)
endif()
