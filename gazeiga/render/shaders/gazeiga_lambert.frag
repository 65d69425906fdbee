#version 330 core
// Textured: the texel (sRGB) times the lit colour (already gamma-encoded per vertex), which is
// pow(linear texel x colour x light, 1/2.2) for a 2.2 gamma texel, as pyrender's PBR shader combines them.
struct Material {
    vec4 base_color_factor;
#ifdef HAS_BASE_COLOR_TEX
    sampler2D base_color_texture;
#endif
};
in vec4 lit_color;
#ifdef HAS_BASE_COLOR_TEX
in vec2 uv_0;
uniform Material material;
#endif
out vec4 frag_color;
void main()
{
#ifdef HAS_BASE_COLOR_TEX
    frag_color = lit_color * texture(material.base_color_texture, uv_0);
#else
    frag_color = lit_color;
#endif
}
