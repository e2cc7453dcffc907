// tsvpov template "default": the head and its hair against a plain background.
//
// An ordinary POV-Ray scene: edit it like any other. tsvpov writes it into the render
// folder as scene.pov, after a header that names three generated includes:
//   TSV_SetupFile  declares TSV_Camera, TSV_CameraLocation, TSV_Background, TSV_LightCount,
//                  TSV_LightPosition[i], TSV_LightColor[i], TSV_KajiyaKay, TSV_HasHead,
//                  TSV_HeadColor, TSV_HairColor, TSV_HasHairShadow
//   TSV_HeadFile   declares TSV_HeadMesh (a mesh2), when TSV_HasHead, and the texture
//                  layer TSV_HairShadow, when TSV_HasHairShadow
//   TSV_HairFile   the strands, placed where it is included
// With Kajiya-Kay shading (the default) the hair's colours are computed by tsvpov from
// TSV_LightPosition / TSV_LightColor and the camera; keep using those for the lights here
// so that the head is lit like the hair.
// With that baked shading the hair the head hides from the camera is left out; if you add
// a floor that should catch its shadow, or a mirror, add the line
// "// tsvpov: keep hidden hair" (as templates/studio.pov does).
#version 3.7;
global_settings { assumed_gamma 1.0 max_trace_level 5 }

#include TSV_SetupFile

// TSV_Alpha is 1 when the image is to have an alpha channel (render --alpha): the
// background is then transparent.
#ifndef (TSV_Alpha) #declare TSV_Alpha = 0; #end
camera { TSV_Camera }
background { color TSV_Background transmit TSV_Alpha }

#for (I, 0, TSV_LightCount - 1)
  light_source { TSV_LightPosition[I] color TSV_LightColor[I] }
#end

#if (TSV_HasHead)
  #include TSV_HeadFile
  object {
    TSV_HeadMesh
    texture {
      pigment { color TSV_HeadColor }
      finish { ambient 0.12 diffuse 0.75 specular 0.1 roughness 0.06 }
    }
    // The hair's shadow on the skin, from tsvpov's light maps (shadow "lights"), by how
    // many hairs lie in the way, where POV-Ray's own is a hard shadow of every strand.
    // While the head wears this layer the hair casts no POV-Ray shadow; without it (in a
    // template of your own), POV-Ray shadows the head with the hair.
    #if (TSV_HasHairShadow) texture { TSV_HairShadow } #end
  }
#end

#include TSV_HairFile
