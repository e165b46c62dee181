<?xml version="1.0"?>
<package format="2">
  <name>vservo_models</name>
  <version>0.1.0</version>
  <description>Robot descriptions, parameter sets, camera presets and scenarios of vservo.</description>
  <maintainer email="vservo@example.org">vservo</maintainer>
  <license>BSD-3-Clause</license>
</package>
