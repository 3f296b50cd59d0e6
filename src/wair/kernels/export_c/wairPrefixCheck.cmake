# wair @VERSION@, @EMITTER@ emitter: run by `cmake --install` before any file is copied. A prefix
# holds one export: another emitter's installed over it would leave its registry header and its
# package files naming this one's library. Refused, naming both.
set(_wair_config "$ENV{DESTDIR}${CMAKE_INSTALL_PREFIX}/${WAIR_CMAKE_DIR}/wairConfig.cmake")
if(EXISTS "${_wair_config}")
  file(STRINGS "${_wair_config}" _wair_line REGEX "^set\\(wair_EMITTER ")
  if(_wair_line AND NOT _wair_line STREQUAL "set(wair_EMITTER \"@EMITTER@\")")
    message(FATAL_ERROR "wair: ${CMAKE_INSTALL_PREFIX} holds another emitter's export "
      "(${_wair_line}); install the @EMITTER@ export into a prefix of its own")
  endif()
endif()
