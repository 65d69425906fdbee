#version 330 core
in vec4 lit_color;
out vec4 frag_color;
void main()
{
    frag_color = lit_color;
}
