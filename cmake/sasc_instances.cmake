# The solvers compiled once per (plant x piece): one generated unit each, from
# cpp/src/instances/instance.cpp.in. A piece is one definitions header, sasc/impl/<piece>_impl.hpp,
# and its list of explicit instantiations in sasc/instances.hpp; a plant's header declares every
# piece `extern template` (SASC_EXTERN_INSTANCES), so no other unit instantiates them. Editing one
# piece's header recompiles that piece's units only.

# Every piece, and the pieces each one calls (its units reference their symbols, so a target with
# the one needs the others to link).
set(SASC_PIECES noise lqr problem estimator sasc ilqr mpc monte_carlo)
set(SASC_PIECE_CALLS_noise "")
set(SASC_PIECE_CALLS_lqr "")
set(SASC_PIECE_CALLS_problem "")
set(SASC_PIECE_CALLS_estimator "")
set(SASC_PIECE_CALLS_sasc estimator lqr noise problem)
set(SASC_PIECE_CALLS_ilqr lqr problem)
set(SASC_PIECE_CALLS_mpc sasc ilqr lqr)
set(SASC_PIECE_CALLS_monte_carlo estimator noise lqr mpc)

# The built-in plants: name, C++ type, header.
set(SASC_PLANTS cartpole double_pendulum dynamic_model)
set(SASC_PLANT_TYPE_cartpole sasc::CartPole)
set(SASC_PLANT_HEADER_cartpole sasc/cartpole.hpp)
set(SASC_PLANT_TYPE_double_pendulum sasc::DoublePendulumCart)
set(SASC_PLANT_HEADER_double_pendulum sasc/double_pendulum.hpp)
set(SASC_PLANT_TYPE_dynamic_model sasc::DynamicModel)
set(SASC_PLANT_HEADER_dynamic_model sasc/dynamic_model.hpp)

# sasc_piece_closure(<out-var> <piece>...): the pieces given and every piece they call, in
# SASC_PIECES order.
function(sasc_piece_closure out)
  set(todo ${ARGN})
  set(have "")
  while(todo)
    list(POP_FRONT todo piece)
    if(NOT piece IN_LIST SASC_PIECES)
      message(FATAL_ERROR "sasc: unknown solver piece '${piece}' (the pieces: ${SASC_PIECES})")
    endif()
    if(NOT piece IN_LIST have)
      list(APPEND have ${piece})
      list(APPEND todo ${SASC_PIECE_CALLS_${piece}})
    endif()
  endwhile()
  set(ordered "")
  foreach(piece IN LISTS SASC_PIECES)
    if(piece IN_LIST have)
      list(APPEND ordered ${piece})
    endif()
  endforeach()
  set(${out} ${ordered} PARENT_SCOPE)
endfunction()

# sasc_add_instances(<target> PLANT <name> [PIECES <piece>...] [UNITS <out-var>])
# sasc_add_instances(<target> PLANT <name> TYPE <C++ type> HEADER <include> [PIECES <piece>...]
#                    [UNITS <out-var>])
# Adds to <target> one generated unit per piece of the plant (all pieces by default; with the
# pieces they call). A built-in plant is named alone; a plant of your own gives its type and the
# header that defines it (as #include "<header>" finds it from <target>'s include directories).
# Targets that compile the same (plant, piece) share its generated file, each with its own flags.
# UNITS names a variable that receives the generated files' paths.
function(sasc_add_instances target)
  cmake_parse_arguments(PARSE_ARGV 1 arg "" "PLANT;TYPE;HEADER;UNITS" "PIECES")
  if(NOT arg_PLANT)
    message(FATAL_ERROR "sasc_add_instances(${target}): PLANT is required")
  endif()
  set(SASC_PLANT_TYPE "${arg_TYPE}")
  set(SASC_PLANT_HEADER "${arg_HEADER}")
  if(NOT SASC_PLANT_TYPE)
    set(SASC_PLANT_TYPE "${SASC_PLANT_TYPE_${arg_PLANT}}")
  endif()
  if(NOT SASC_PLANT_HEADER)
    set(SASC_PLANT_HEADER "${SASC_PLANT_HEADER_${arg_PLANT}}")
  endif()
  if(NOT SASC_PLANT_TYPE OR NOT SASC_PLANT_HEADER)
    message(FATAL_ERROR "sasc_add_instances(${target}): '${arg_PLANT}' is not a built-in plant "
                        "(${SASC_PLANTS}); give its TYPE and HEADER")
  endif()
  set(pieces ${arg_PIECES})
  if(NOT pieces)
    set(pieces ${SASC_PIECES})
  endif()
  sasc_piece_closure(pieces ${pieces})
  set(units "")  # a function sees its caller's variables: start this list empty
  foreach(SASC_PIECE IN LISTS pieces)
    set(unit "${PROJECT_BINARY_DIR}/instances/${arg_PLANT}_${SASC_PIECE}.cpp")
    # configure_file rewrites the unit only when its text changes: a reconfigure recompiles nothing.
    configure_file("${PROJECT_SOURCE_DIR}/cpp/src/instances/instance.cpp.in" "${unit}" @ONLY)
    target_sources(${target} PRIVATE "${unit}")
    list(APPEND units "${unit}")
  endforeach()
  if(arg_UNITS)
    set(${arg_UNITS} ${units} PARENT_SCOPE)
  endif()
endfunction()
