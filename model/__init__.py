"""The symbolic model: parameters, scenario files and the CasADi equations of motion."""
