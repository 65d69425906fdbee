#version 330 core
struct DirectionalLight { vec3 color; float intensity; vec3 direction; };
struct Material {
    vec4 base_color_factor;
#ifdef HAS_BASE_COLOR_TEX
    sampler2D base_color_texture;
#endif
};
layout(location = 0) in vec3 position;
layout(location = NORMAL_LOC) in vec3 normal;
#ifdef HAS_BASE_COLOR_TEX
layout(location = TEXCOORD_0_LOC) in vec2 texcoord_0;
out vec2 uv_0;
#endif
layout(location = COLOR_0_LOC) in vec4 color_0;
layout(location = INST_M_LOC) in mat4 inst_m;
uniform mat4 M;
uniform mat4 V;
uniform mat4 P;
uniform Material material;
uniform DirectionalLight directional_lights[MAX_DIRECTIONAL_LIGHTS];
uniform int n_directional_lights;
uniform vec3 ambient_light;
out vec4 lit_color;
void main()
{
    mat4 model = M * inst_m;
    gl_Position = P * V * model * vec4(position, 1.0);
    vec3 n = normalize(mat3(model) * normal);  // node poses are rigid: no inverse-transpose needed
    vec3 light = ambient_light;
    for (int i = 0; i < n_directional_lights; i++) {
        light += directional_lights[i].color * directional_lights[i].intensity
                 * max(dot(n, -directional_lights[i].direction), 0.0);
    }
    vec4 base = material.base_color_factor * color_0;
    lit_color = vec4(pow(clamp(base.rgb * light, 0.0, 1.0), vec3(1.0 / 2.2)), base.a);
#ifdef HAS_BASE_COLOR_TEX
    uv_0 = texcoord_0;
#endif
}
