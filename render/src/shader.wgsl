// GUARD's one render pipeline: colour (sRGB target, linear output), the id
// mask and view depth in metres, from the same triangles. Deterministic: no
// time, no derivatives, noise from integer hashes of world position and
// pixel coordinates only.

struct Globals {
    view_proj: mat4x4<f32>,
    cam_pos: vec4<f32>,     // xyz camera centre
    cam_fwd: vec4<f32>,     // xyz optical axis
    sun_dir: vec4<f32>,     // xyz towards the sun
    sun_color: vec4<f32>,   // rgb irradiance
    ambient: vec4<f32>,     // rgb sky light
    fog: vec4<f32>,         // rgb haze colour, w extinction per metre
    params: vec4<f32>,      // x ir on (0/1), y ir power, z noise sigma, w noise seed
    shadow_view_proj: mat4x4<f32>, // world to the sun's shadow map
    shadow: vec4<f32>,      // x sun shadows on (0/1), y texel in uv, z depth bias
};

@group(0) @binding(0) var<uniform> g: Globals;
@group(0) @binding(1) var shadow_map: texture_depth_2d;
@group(0) @binding(2) var shadow_sampler: sampler_comparison;

struct VsIn {
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec3<f32>,
    @location(3) id: u32,
    @location(4) material: u32,
};

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) world: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) color: vec3<f32>,
    @location(3) @interpolate(flat) id: u32,
    @location(4) @interpolate(flat) material: u32,
};

struct FsOut {
    @location(0) color: vec4<f32>,
    @location(1) id: u32,
    @location(2) depth: f32,
};

@vertex
fn vs_main(v: VsIn) -> VsOut {
    var o: VsOut;
    o.clip = g.view_proj * vec4<f32>(v.pos, 1.0);
    o.world = v.pos;
    o.normal = v.normal;
    o.color = v.color;
    o.id = v.id;
    o.material = v.material;
    return o;
}

// Depth only, from the sun: the shadow map.
@vertex
fn vs_shadow(v: VsIn) -> @builtin(position) vec4<f32> {
    return g.shadow_view_proj * vec4<f32>(v.pos, 1.0);
}

// How much of the sun reaches `w` (0 in shadow, 1 lit), 3 x 3 filtered.
fn sunlit(w: vec3<f32>, n: vec3<f32>) -> f32 {
    if g.shadow.x < 0.5 {
        return 1.0;
    }
    let p = g.shadow_view_proj * vec4<f32>(w + n * 0.04, 1.0);
    let uv = vec2<f32>(p.x * 0.5 + 0.5, 0.5 - p.y * 0.5);
    if uv.x < 0.0 || uv.x > 1.0 || uv.y < 0.0 || uv.y > 1.0 || p.z > 1.0 {
        return 1.0;
    }
    var s = 0.0;
    for (var i = -1; i <= 1; i = i + 1) {
        for (var j = -1; j <= 1; j = j + 1) {
            let o = vec2<f32>(f32(i), f32(j)) * g.shadow.y;
            s = s + textureSampleCompareLevel(shadow_map, shadow_sampler, uv + o, p.z - g.shadow.z);
        }
    }
    return s / 9.0;
}

fn hash2(p: vec2<i32>) -> f32 {
    var h: u32 = bitcast<u32>(p.x) * 374761393u + bitcast<u32>(p.y) * 668265263u;
    h = (h ^ (h >> 13u)) * 1274126177u;
    h = h ^ (h >> 16u);
    return f32(h & 0xffffu) / 65535.0;
}

fn vnoise(p: vec2<f32>) -> f32 {
    let i = vec2<i32>(floor(p));
    let f = fract(p);
    let u = f * f * (3.0 - 2.0 * f);
    let a = hash2(i);
    let b = hash2(i + vec2<i32>(1, 0));
    let c = hash2(i + vec2<i32>(0, 1));
    let d = hash2(i + vec2<i32>(1, 1));
    return mix(mix(a, b, u.x), mix(c, d, u.x), u.y);
}

// Albedo after the material's procedural detail.
fn cell_noise(p: vec2<f32>) -> f32 {
    return hash2(vec2<i32>(floor(p)));
}

// Grass and soil detail: smooth clumps a few decimetres across, blades a
// couple of centimetres across (blocky cells read as tiles up close).
fn tufts(p: vec2<f32>) -> f32 {
    let clumps = vnoise(p * 2.3) * 0.6 + vnoise(p * 7.1) * 0.4;
    let blades = vnoise(p * 41.0);
    return 0.72 + 0.36 * clumps + 0.22 * (blades - 0.5);
}

fn albedo(m: u32, base: vec3<f32>, w: vec3<f32>) -> vec3<f32> {
    if m == 1u {
        // Ground: patches of drier and greener grass, soil showing through,
        // and tufts a few centimetres across.
        let coarse = vnoise(w.xy * 0.15);
        let c = mix(base, vec3<f32>(0.32, 0.27, 0.16), smoothstep(0.45, 0.8, coarse) * 0.6);
        return c * tufts(w.xy);
    }
    if m == 5u {
        return base * tufts(w.xy);
    }
    if m == 2u {
        let n = cell_noise(w.xy * 5.0 + w.z * 4.0);
        return base * (0.65 + 0.7 * n);
    }
    if m == 3u {
        let n = cell_noise(w.xy * 40.0 + w.z * 25.0);
        return base * (0.85 + 0.3 * n);
    }
    return base;
}

// Near-infrared reflectance guessed from visible albedo and material:
// vegetation is bright in NIR, soil and fur middling, paint as its luminance.
fn nir(m: u32, a: vec3<f32>) -> f32 {
    let lum = dot(a, vec3<f32>(0.3, 0.5, 0.2));
    let green = max(a.g - max(a.r, a.b), 0.0);
    var r = lum + 2.5 * green;
    if m == 3u {
        r = 0.35 + lum;
    }
    return clamp(r, 0.02, 0.9);
}

@fragment
fn fs_main(v: VsOut) -> FsOut {
    var o: FsOut;
    let n = normalize(v.normal);
    let a = albedo(v.material, v.color, v.world);
    let to_cam = g.cam_pos.xyz - v.world;
    var c: vec3<f32>;
    if g.params.x > 0.5 {
        // Night: infrared illuminator beside the lens, inverse-square, grey.
        let d2 = dot(to_cam, to_cam);
        let lambert = max(dot(n, to_cam) * inverseSqrt(d2), 0.0);
        let r = nir(v.material, a);
        c = vec3<f32>(r * (g.params.y / d2 * (0.25 + 0.75 * lambert) + g.ambient.r));
        if v.material == 6u {
            // Eye-shine: the tapetum sends the illuminator straight back.
            c = vec3<f32>(min(0.7 + g.params.y / d2 * 4.0, 1.0));
        }
    } else {
        let lambert = max(dot(n, g.sun_dir.xyz), 0.0);
        let lit = select(1.0, sunlit(v.world, n), lambert > 0.0);
        c = a * (g.ambient.rgb * (0.6 + 0.4 * n.z) + g.sun_color.rgb * lambert * lit);
        if v.material == 4u {
            c = c + vec3<f32>(0.08) * g.sun_color.rgb;
        }
        if v.material == 6u {
            // A wet eye's glint of the sky.
            c = c + vec3<f32>(0.05) * g.ambient.rgb * max(n.z, 0.0);
        }
    }
    if g.fog.w > 0.0 {
        c = mix(c, g.fog.rgb, 1.0 - exp(-g.fog.w * length(to_cam)));
    }
    if g.params.z > 0.0 {
        let p = vec2<i32>(v.clip.xy);
        let s = i32(g.params.w);
        let n1 = hash2(p + vec2<i32>(s * 7919, s * 104729));
        let n2 = hash2(p.yx + vec2<i32>(s * 15485863, 31));
        // Sum of two uniforms: a triangular, roughly Gaussian grain.
        c = c + vec3<f32>((n1 + n2 - 1.0) * g.params.z * 1.7);
    }
    o.color = vec4<f32>(clamp(c, vec3<f32>(0.0), vec3<f32>(1.0)), 1.0);
    o.id = v.id;
    o.depth = dot(-to_cam, g.cam_fwd.xyz);
    return o;
}
