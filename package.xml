<?xml version="1.0" encoding="UTF-8" standalone="no" ?>
<package format="1" xmlns="https://wiki.freecad.org/Package_Metadata">
  <name>MicroPattern</name>
  <description>Uniform micro-patterning of arbitrary surfaces: places points at a given pitch on CAD faces, with their normals and the 5-axis machine translations and A/B angles to drill or texture them. Includes a headless command line.</description>
  <version>0.1.0</version>
  <date>2026-12-13</date>
  <maintainer email="micropattern@example.org">MicroPattern developers</maintainer>
  <license file="LICENSE">LGPL-2.1-or-later</license>
  <url type="repository" branch="main">https://example.org/micropattern/MicroPattern</url>
  <url type="bugtracker">https://example.org/micropattern/MicroPattern/issues</url>
  <icon>resources/icons/MicroPattern.svg</icon>
  <freecadmin>0.20.0</freecadmin>
  <depend>numpy</depend>
  <depend>scipy</depend>
  <depend>matplotlib</depend>
  <!-- optional: the surface distance, level sets, chains, placement, the quality report's
       searches and the CSV text compiled (numba); without it numpy and scipy do the same,
       slower -->
  <depend optional="true">numba</depend>

  <content>
    <workbench>
      <classname>MicroPatternWorkbench</classname>
      <subdirectory>./</subdirectory>
      <icon>resources/icons/MicroPattern.svg</icon>
    </workbench>
  </content>
</package>
