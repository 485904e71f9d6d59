# Installs the build tree to a scratch prefix and builds + runs tests/consumer against it.
file(REMOVE_RECURSE ${WORK_DIR})
execute_process(COMMAND ${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${WORK_DIR}/prefix
                RESULT_VARIABLE rc OUTPUT_QUIET)
if(rc)
  message(FATAL_ERROR "install failed (${rc})")
endif()
# A sanitized library needs a consumer built the same way (the sanitizer's run time first).
set(flags "")
if(SANITIZE)
  set(flags "-fsanitize=${SANITIZE}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -S ${SOURCE_DIR} -B ${WORK_DIR}/build -G ${GENERATOR}
                        -DCMAKE_PREFIX_PATH=${WORK_DIR}/prefix -DCMAKE_BUILD_TYPE=Release
                        "-DCMAKE_CXX_FLAGS=${flags}" "-DCMAKE_EXE_LINKER_FLAGS=${flags}"
                RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "configuring the consumer against the installed package failed (${rc})")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${WORK_DIR}/build RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "building the consumer failed (${rc})")
endif()
execute_process(COMMAND ${WORK_DIR}/build/consumer RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "the consumer did not recover the poses or read the configuration (${rc})")
endif()
# The MRPT consumer, when the package was built with MRPT.
if(EXISTS ${WORK_DIR}/build/consumer_mrpt)
  execute_process(COMMAND ${WORK_DIR}/build/consumer_mrpt RESULT_VARIABLE rc)
  if(rc)
    message(FATAL_ERROR "the MRPT consumer did not recover the poses (${rc})")
  endif()
elseif(WITH_MRPT)
  message(FATAL_ERROR "barymap was built with MRPT, and the installed package's mrpt component was not found")
endif()
# The installed tool runs from the prefix alone (its RUNPATH finds the libraries).
execute_process(COMMAND ${WORK_DIR}/prefix/bin/barymap --version RESULT_VARIABLE rc OUTPUT_VARIABLE version)
if(rc OR NOT version MATCHES "^barymap [0-9]+\\.[0-9]+\\.[0-9]+")
  message(FATAL_ERROR "the installed barymap --version failed (${rc}): ${version}")
endif()
# ... and hands the mapping commands to the installed barymap-mapping beside it.
execute_process(COMMAND ${WORK_DIR}/prefix/bin/barymap map --help RESULT_VARIABLE rc OUTPUT_VARIABLE help)
if(rc OR NOT help MATCHES "^usage: barymap map ")
  message(FATAL_ERROR "the installed barymap map --help failed (${rc}): ${help}")
endif()
# With MRPT, the installed barymap-mapping loads its MRPT module from the prefix for a rawlog
# (this one is not one: the rawlog reader, not the loader, must say so).
if(WITH_MRPT)
  file(WRITE ${WORK_DIR}/not_a.rawlog "not a rawlog\n")
  execute_process(COMMAND ${WORK_DIR}/prefix/bin/barymap map ${WORK_DIR}/not_a.rawlog -o ${WORK_DIR}/rawlog_out
                  RESULT_VARIABLE rc ERROR_VARIABLE err)
  if(NOT rc EQUAL 1 OR err MATCHES "cannot load" OR NOT err MATCHES "rawlog '.*', entry 0")
    message(FATAL_ERROR "the installed barymap did not read a rawlog through its MRPT module (${rc}): ${err}")
  endif()
endif()
