"""Form-finding: the shape a network of given force densities takes, and checks of the result (issue 13).

:mod:`tenscli.formfind.fdm` is the force density method; :mod:`tenscli.formfind.checks`
projects the forces onto an exact equilibrium of the found shape and checks what a
tensegrity needs: tendons in tension, mechanisms and whether prestress stabilises them.
"""
