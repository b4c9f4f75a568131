# A program outside the tree that uses the installed package, as a user's
# project would: find_package(alper) and the alper:: targets.
cmake_minimum_required(VERSION 3.25)
project(alper_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
find_package(alper 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE alper::campaign)
