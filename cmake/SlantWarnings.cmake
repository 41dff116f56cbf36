# One place that sets the warnings for every target of the project's own code.
function(slant_warnings target)
  target_compile_options(${target} PRIVATE
    -Wall -Wextra -Wconversion -Wshadow -pedantic -Werror)
endfunction()
