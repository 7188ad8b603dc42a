"""Protocol files (the semantic memory, see planners.protocol_file) that ship with therblig."""
