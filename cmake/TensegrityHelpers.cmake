# tensegrity_add_library(<module> SOURCES <files...> PUBLIC_DEPS <targets...> PRIVATE_DEPS <...>)
# Builds the listed sources of src/<module>/ into tensegrity_<module>, aliased
# Tensegrity::<module>, and installs the public headers (src/<module>/*.h, not internal/) as
# include/tensegrity/<module>/. In-tree and installed code both include headers as
# "<module>/<file>.h".
#
# Each module is its own package component: its targets go to the export set
# Tensegrity_<module>Targets, and the modules it links (Tensegrity::<other> among its deps) are
# recorded in the global property TENSEGRITY_REQUIRES_<module>, so that
# find_package(Tensegrity COMPONENTS <module>) loads that module, the modules it needs and only
# their third-party packages (see cmake/TensegrityConfig.cmake.in).
function(tensegrity_add_library module)
  cmake_parse_arguments(ARG "" "" "PUBLIC_DEPS;PRIVATE_DEPS;SOURCES" ${ARGN})
  set(target tensegrity_${module})
  add_library(${target} ${ARG_SOURCES})
  add_library(Tensegrity::${module} ALIAS ${target})
  set_target_properties(${target} PROPERTIES EXPORT_NAME ${module} OUTPUT_NAME tensegrity_${module})
  target_include_directories(${target} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/src>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/tensegrity>)
  target_compile_features(${target} PUBLIC cxx_std_20)
  target_compile_options(${target} PRIVATE $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic>)
  target_link_libraries(${target} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  file(GLOB headers CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.h)
  install(FILES ${headers} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/tensegrity/${module})
  install(TARGETS ${target} EXPORT Tensegrity_${module}Targets
    ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
    LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
    RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  set(requires "")
  foreach(dep IN LISTS ARG_PUBLIC_DEPS ARG_PRIVATE_DEPS)
    if(dep MATCHES "^Tensegrity::(.+)$")
      list(APPEND requires ${CMAKE_MATCH_1})
    endif()
  endforeach()
  set_property(GLOBAL APPEND PROPERTY TENSEGRITY_MODULES ${module})
  set_property(GLOBAL PROPERTY TENSEGRITY_REQUIRES_${module} "${requires}")
endfunction()
