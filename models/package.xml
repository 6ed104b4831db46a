<?xml version="1.0"?>
<package format="2">
  <name>fmil_drake_models</name>
  <version>0.1.0</version>
  <description>UR5 (CB3), pen and whiteboard models of fmil-drake, authored from published
    parameters (see tools/make_ur5_urdf.py and docs/DESIGN.md).</description>
  <maintainer email="dev@fmil-drake.invalid">fmil-drake developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
