# find_package(wair): the generated C of wair @VERSION@, @EMITTER@ emitter (source hash @SOURCE_HASH@).
# Targets: wair::wair_@EMITTER@, and wair::wair, which links it.
include("${CMAKE_CURRENT_LIST_DIR}/wairTargets.cmake")
if(NOT TARGET wair::wair)
  add_library(wair::wair INTERFACE IMPORTED)
  set_target_properties(wair::wair PROPERTIES INTERFACE_LINK_LIBRARIES wair::wair_@EMITTER@)
endif()
set(wair_EMITTER "@EMITTER@")
set(wair_SOURCE_HASH "@SOURCE_HASH@")
