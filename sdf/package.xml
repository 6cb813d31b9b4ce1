<?xml version="1.0"?>
<package format="2">
  <name>drake_jump</name>
  <version>0.1.0</version>
  <description>Model files of drake_jump: the planar four-segment jumper (SDF) and its muscle parameter sets (YAML).</description>
  <maintainer email="drake-jump@example.org">drake_jump</maintainer>
  <license>BSD-3-Clause</license>
</package>
