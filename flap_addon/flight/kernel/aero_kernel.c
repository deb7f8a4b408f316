/* Flap's per-triangle aerodynamics inside MuJoCo's step (flap_addon/flight/compiled.py).
 *
 * Installed as mjcb_passive, flap_passive runs at every stage of every mj_step, on the
 * batch's threads and without the GIL. The callback is process-global, so each model
 * carries its own table, the custom numeric field FLAP_TABLE_NAME (compiled.py writes it);
 * a model without one is left alone. For each body the table lists, the body's twist at
 * its centre of mass in its own axes is read from cvel, the wrench follows from its
 * triangles exactly as NumpyDrag computes it (drag.py, the reference), and its generalised
 * force is added to qfrc_passive through the dof chain, as mj_applyFT would.
 *
 * Only mjModel and mjData fields are read: nothing links against libmujoco, so one library
 * serves a platform, but only the MuJoCo whose headers it was built with (its layout of
 * those structs): flap_header_version says which. Build without -ffast-math: it would
 * change floating point for the whole process (Blender included).
 */
#include <math.h>
#include <string.h>

#include <mujoco/mjdata.h>
#include <mujoco/mjmodel.h>
#include <mujoco/mujoco.h>

#if defined(_WIN32)
#define FLAP_EXPORT __declspec(dllexport)
#else
#define FLAP_EXPORT __attribute__((visibility("default")))
#endif

#define FLAP_TABLE_NAME "flap_aero"
#define FLAP_MAGIC 1179402576.0 /* "FLAP" read as a big-endian int32 */
#define FLAP_FORMAT 1.0
#define HEADER 5      /* magic, format, law (0 drag, 1 lift), bodies, slots */
#define BODY_FIELDS 3 /* body id, first slot, slots */
#define FIELDS 11     /* per slot: J row [n, r x n] (6), -1/2 rho Cd A, lever r (3), |r|^2 */
#define LANES 4       /* a body's slots come in fours; a slot past its triangles is all zero */

FLAP_EXPORT int flap_header_version(void) { return mjVERSION_HEADER; }
FLAP_EXPORT int flap_table_format(void) { return (int)FLAP_FORMAT; }

/* Whether `size` doubles from `table` are a table this library reads. */
static int readable(const mjtNum* table, int size) {
  if (size < HEADER || table[0] != FLAP_MAGIC || table[1] != FLAP_FORMAT) return 0;
  return size == HEADER + BODY_FIELDS * (int)table[3] + FIELDS * (int)table[4];
}

/* The model's table, or NULL when it has none (or one this library cannot read). */
static const mjtNum* flap_table(const mjModel* m) {
  for (int i = 0; i < m->nnumeric; i++) {
    if (strcmp(m->names + m->name_numericadr[i], FLAP_TABLE_NAME) != 0) continue;
    const mjtNum* table = m->numeric_data + m->numeric_adr[i];
    return readable(table, m->numeric_size[i]) ? table : NULL;
  }
  return NULL;
}

/* LANES doubles, one per slot, with IEEE arithmetic lane by lane (clang's vector extension:
 * SSE2 or NEON, the same bits on every CPU, as long as nothing is contracted into FMAs). */
typedef double lanes __attribute__((vector_size(LANES * sizeof(double))));

static inline __attribute__((always_inline)) lanes load(const mjtNum* values) {
  lanes result;
  memcpy(&result, values, sizeof result);
  return result;
}

/* One body's wrench [force, torque about its centre of mass] from its twist [v, w], both in
 * its own axes, over its slots [first, first + slots) of the field-major arrays `field`
 * (`total` slots each): NumpyDrag.wrenches for one body, each sum taken over LANES partial
 * sums instead of numpy's one. */
static inline __attribute__((always_inline)) void wrench_of(
    const mjtNum* field, int total, int first, int slots, int lift, const mjtNum twist[6], mjtNum wrench[6]) {
  const mjtNum v0 = twist[0], v1 = twist[1], v2 = twist[2], w0 = twist[3], w1 = twist[4], w2 = twist[5];
  const mjtNum c0 = v1 * w2 - v2 * w1, c1 = v2 * w0 - v0 * w2, c2 = v0 * w1 - v1 * w0; /* v x w */
  const mjtNum spin_squared = w0 * w0 + w1 * w1 + w2 * w2;
  const mjtNum speed_squared = v0 * v0 + v1 * v1 + v2 * v2;
  lanes sum[6] = {0};
  for (int t = first; t < first + slots; t += LANES) {
    lanes row[6];
    for (int k = 0; k < 6; k++) row[k] = load(field + k * total + t);
    lanes normal_speed = v0 * row[0] + v1 * row[1] + v2 * row[2] + w0 * row[3] + w1 * row[4] + w2 * row[5];
    lanes size;
    if (lift) { /* |v + w x r|^2 = |v|^2 + 2 r.(v x w) + |w|^2 |r|^2 - (w.r)^2 */
      lanes r0 = load(field + 7 * total + t), r1 = load(field + 8 * total + t), r2 = load(field + 9 * total + t);
      lanes along = w0 * r0 + w1 * r1 + w2 * r2;
      lanes squared = 2.0 * (c0 * r0 + c1 * r1 + c2 * r2) - along * along +
                      spin_squared * load(field + 10 * total + t) + speed_squared;
      /* rounding must not make it less than the normal speed's square */
      size = __builtin_elementwise_sqrt(__builtin_elementwise_max(squared, normal_speed * normal_speed));
    } else {
      size = __builtin_elementwise_abs(normal_speed);
    }
    lanes force = size * normal_speed * load(field + 6 * total + t);
    for (int k = 0; k < 6; k++) sum[k] += force * row[k];
  }
  for (int k = 0; k < 6; k++) wrench[k] = (sum[k][0] + sum[k][1]) + (sum[k][2] + sum[k][3]);
}

typedef void (*wrench_function)(const mjtNum*, int, int, int, int, const mjtNum*, mjtNum*);

static void wrench_baseline(const mjtNum* field, int total, int first, int slots, int lift,
                            const mjtNum twist[6], mjtNum wrench[6]) {
  wrench_of(field, total, first, slots, lift, twist, wrench);
}

#if defined(__x86_64__)
#include <cpuid.h>

/* The same arithmetic in one AVX2 register per LANES (the same bits: lane by lane IEEE,
 * no FMA), about twice as fast as SSE2's two halves. */
__attribute__((target("avx2"))) static void wrench_avx2(const mjtNum* field, int total, int first,
                                                        int slots, int lift, const mjtNum twist[6],
                                                        mjtNum wrench[6]) {
  wrench_of(field, total, first, slots, lift, twist, wrench);
}

/* Whether the CPU has AVX2 and the operating system saves its registers. */
static int has_avx2(void) {
  unsigned a, b, c, d;
  if (!__get_cpuid(1, &a, &b, &c, &d) || !(c & bit_OSXSAVE) || !(c & bit_AVX)) return 0;
  unsigned low, high;
  __asm__("xgetbv" : "=a"(low), "=d"(high) : "c"(0));
  if ((low & 6) != 6 || __get_cpuid_max(0, 0) < 7) return 0;
  __cpuid_count(7, 0, a, b, c, d);
  return (b & bit_AVX2) != 0;
}
#endif

static wrench_function body_wrench = wrench_baseline;

/* Chooses the fastest arithmetic this CPU has; call once, before any step. Returns the
 * vector width in doubles it works in (2: SSE2 or NEON, 4: AVX2). */
FLAP_EXPORT int flap_init(void) {
#if defined(__x86_64__)
  if (has_avx2()) {
    body_wrench = wrench_avx2;
    return 4;
  }
#endif
  body_wrench = wrench_baseline;
  return 2;
}

/* Body wrenches of `count` creatures from their twists, (count, bodies, 6) each: the
 * arithmetic of flap_passive, exposed to be checked against NumpyDrag. Returns -1 for a
 * table this library cannot read, else 0. */
FLAP_EXPORT int flap_wrenches(const mjtNum* table, int size, int count, const mjtNum* twists,
                              mjtNum* wrenches) {
  if (!readable(table, size)) return -1;
  int lift = table[2] != 0, bodies = (int)table[3], total = (int)table[4];
  const mjtNum* body = table + HEADER;
  const mjtNum* field = body + BODY_FIELDS * bodies;
  for (int n = 0; n < count; n++) {
    for (int b = 0; b < bodies; b++) {
      const mjtNum* entry = body + BODY_FIELDS * b;
      int offset = 6 * (n * bodies + b);
      body_wrench(field, total, (int)entry[1], (int)entry[2], lift, twists + offset, wrenches + offset);
    }
  }
  return 0;
}

/* Add a world wrench at `point` on body `id` to qfrc, as mj_applyFT does: through the dofs
 * from the body's own (or its nearest ancestor's with dofs) to the root. */
static void apply_wrench(const mjModel* m, const mjData* d, int id, const mjtNum point[3],
                         const mjtNum force[3], const mjtNum torque[3], mjtNum* qfrc) {
  while (id > 0 && m->body_dofnum[id] == 0) id = m->body_parentid[id];
  if (id <= 0) return;
  const mjtNum* centre = d->subtree_com + 3 * m->body_rootid[id];
  mjtNum offset[3] = {point[0] - centre[0], point[1] - centre[1], point[2] - centre[2]};
  mjtNum moment[3] = {torque[0] + offset[1] * force[2] - offset[2] * force[1],
                      torque[1] + offset[2] * force[0] - offset[0] * force[2],
                      torque[2] + offset[0] * force[1] - offset[1] * force[0]};
  for (int dof = m->body_dofadr[id] + m->body_dofnum[id] - 1; dof >= 0; dof = m->dof_parentid[dof]) {
    const mjtNum* axis = d->cdof + 6 * dof; /* rotation, then translation */
    qfrc[dof] += axis[0] * moment[0] + axis[1] * moment[1] + axis[2] * moment[2] +
                 axis[3] * force[0] + axis[4] * force[1] + axis[5] * force[2];
  }
}

/* mjcb_passive: every listed body's aerodynamic wrench into qfrc_passive. */
FLAP_EXPORT void flap_passive(const mjModel* m, mjData* d) {
  const mjtNum* table = flap_table(m);
  if (!table) return;
  int lift = table[2] != 0, bodies = (int)table[3], total = (int)table[4];
  const mjtNum* body = table + HEADER;
  const mjtNum* field = body + BODY_FIELDS * bodies;
  for (int b = 0; b < bodies; b++, body += BODY_FIELDS) {
    int id = (int)body[0];
    const mjtNum* axes = d->xmat + 9 * id; /* row-major: column k is the body's axis k */
    const mjtNum* point = d->xipos + 3 * id;
    const mjtNum* velocity = d->cvel + 6 * id; /* at the root's subtree com: rotation, translation */
    const mjtNum* centre = d->subtree_com + 3 * m->body_rootid[id];
    const mjtNum* spin = velocity;
    mjtNum offset[3] = {point[0] - centre[0], point[1] - centre[1], point[2] - centre[2]};
    mjtNum linear[3] = {velocity[3] - (offset[1] * spin[2] - offset[2] * spin[1]),
                        velocity[4] - (offset[2] * spin[0] - offset[0] * spin[2]),
                        velocity[5] - (offset[0] * spin[1] - offset[1] * spin[0])};
    mjtNum twist[6], wrench[6];
    for (int k = 0; k < 3; k++) {
      twist[k] = axes[k] * linear[0] + axes[3 + k] * linear[1] + axes[6 + k] * linear[2];
      twist[3 + k] = axes[k] * spin[0] + axes[3 + k] * spin[1] + axes[6 + k] * spin[2];
    }
    body_wrench(field, total, (int)body[1], (int)body[2], lift, twist, wrench);
    mjtNum force[3], torque[3];
    for (int k = 0; k < 3; k++) {
      force[k] = axes[3 * k] * wrench[0] + axes[3 * k + 1] * wrench[1] + axes[3 * k + 2] * wrench[2];
      torque[k] = axes[3 * k] * wrench[3] + axes[3 * k + 1] * wrench[4] + axes[3 * k + 2] * wrench[5];
    }
    apply_wrench(m, d, id, point, force, torque, d->qfrc_passive);
  }
}
