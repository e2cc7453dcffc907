// tsvpov template "studio": head and hair on a checkered floor, in front of a sky that
// darkens towards the horizon. The sky is only a backdrop: without radiosity it lights
// nothing, and all the light comes from the scene's lights.
//
// See templates/default.pov for the names tsvpov declares.
//
// The floor catches the shadow of the hair behind the head, so that hair is written too:
// tsvpov: keep hidden hair
#version 3.7;
global_settings { assumed_gamma 1.0 max_trace_level 5 }

#include TSV_SetupFile

camera { TSV_Camera }
sky_sphere {
  pigment { gradient y color_map { [0 color TSV_Background * 0.6] [1 color TSV_Background] } }
}

#for (I, 0, TSV_LightCount - 1)
  light_source { TSV_LightPosition[I] color TSV_LightColor[I] }
#end

plane {
  y, -2.4
  texture {
    pigment { checker color rgb 0.55 color rgb 0.45 scale 0.5 }
    finish { ambient 0.1 diffuse 0.7 }
  }
}

#if (TSV_HasHead)
  #include TSV_HeadFile
  object {
    TSV_HeadMesh
    texture {
      pigment { color TSV_HeadColor }
      finish { ambient 0.12 diffuse 0.75 specular 0.1 roughness 0.06 }
    }
  }
#end

// In "povray" shading mode this finish lights the hair; Kajiya-Kay mode replaces it.
#declare TSV_HairFinish = finish { ambient 0.1 diffuse 0.6 specular 0.3 roughness 0.015 }
#include TSV_HairFile
