# The 'tensegrity' command-line front end: flags -> options structs; no physics here.
set(cli_sources
  commands.cc
  json_output.cc
  locomotion_commands.cc
  main.cc
  simulate_commands.cc)
find_package(CLI11 REQUIRED)
add_executable(tensegrity ${cli_sources})
add_executable(tensegrity_cli ALIAS tensegrity)
target_include_directories(tensegrity PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(tensegrity PRIVATE Tensegrity::formfind Tensegrity::search Tensegrity::study
  CLI11::CLI11 nlohmann_json::nlohmann_json)
target_link_libraries(tensegrity PRIVATE Tensegrity::locomotion)  # step-library, plan
target_compile_definitions(tensegrity PRIVATE
  TENSEGRITY_VERSION="${PROJECT_VERSION}"
  TENSEGRITY_FIGURES_SCRIPT="${PROJECT_SOURCE_DIR}/scripts/figures.py")
if(TARGET Tensegrity::simulate)
  target_link_libraries(tensegrity PRIVATE Tensegrity::simulate)
endif()
install(TARGETS tensegrity RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
