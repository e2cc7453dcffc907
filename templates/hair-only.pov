// tsvpov template "hair-only": the strands alone, no head: for looking at the combing.
//
// See templates/default.pov for the names tsvpov declares.
#version 3.7;
global_settings { assumed_gamma 1.0 }

#include TSV_SetupFile

// TSV_Alpha is 1 when the image is to have an alpha channel (render --alpha): the
// background is then transparent.
#ifndef (TSV_Alpha) #declare TSV_Alpha = 0; #end
camera { TSV_Camera }
background { color TSV_Background transmit TSV_Alpha }
#for (I, 0, TSV_LightCount - 1)
  light_source { TSV_LightPosition[I] color TSV_LightColor[I] }
#end

#include TSV_HairFile
