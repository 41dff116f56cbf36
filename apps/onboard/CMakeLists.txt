# slant::onboard — the processing chain behind the links, shared by the replay and the daemon.
add_library(slant_onboard onboard_chain.cpp)
add_library(slant::onboard ALIAS slant_onboard)
target_include_directories(slant_onboard PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(slant_onboard PUBLIC slant::core slant::config slant::hokuyo slant::mavlink)
slant_warnings(slant_onboard)
