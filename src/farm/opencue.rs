//! An OpenCue job spec (cjsl 1.15 XML, as pyoutline's cue backend writes it): a `map` layer over
//! the job's frames with the chunk size, and a `reduce` layer with a layer-on-layer dependency
//! on it. Cuebot substitutes `#FRAME_START#`/`#FRAME_END#` in each chunk's command.

use super::{sh_join, JobFile, JobSpec};

pub const SPEC: &str = "job.cjsl.xml";
pub const SPEC_VERSION: &str = "1.15";

pub fn files(spec: &JobSpec) -> Vec<JobFile> {
    let exe = spec.rigidseg.display().to_string();
    // `--within` clips a last chunk that would run past the job's frames.
    let mut map = vec![exe.clone()];
    map.extend(spec.map_args("#FRAME_START#", "#FRAME_END#", true));
    let mut reduce = vec![exe];
    reduce.extend(spec.reduce_args());
    let job = xml_name(&spec.name);
    let layer = |name: &str, kind: &str, cmd: &str, range: &str, chunk: u64| {
        format!(
            "      <layer name=\"{name}\" type=\"{kind}\">\n\
             \x20       <cmd>{cmd}</cmd>\n\
             \x20       <range>{range}</range>\n\
             \x20       <chunk>{chunk}</chunk>\n\
             \x20       <env/>\n\
             \x20       <services>\n\
             \x20         <service>shell</service>\n\
             \x20       </services>\n\
             \x20       <outputs/>\n\
             \x20     </layer>\n",
            cmd = escape(cmd)
        )
    };
    let text = format!(
        "<?xml version=\"1.0\"?>\n\
         <!DOCTYPE spec PUBLIC \"SPI Cue  Specification Language\" \"http://localhost:8080/spcue/dtd/cjsl-{SPEC_VERSION}.dtd\">\n\
         <spec>\n\
         \x20 <facility>local</facility>\n\
         \x20 <show>{show}</show>\n\
         \x20 <shot>{shot}</shot>\n\
         \x20 <user>{user}</user>\n\
         \x20 <job name=\"{job}\">\n\
         \x20   <paused>False</paused>\n\
         \x20   <priority>1</priority>\n\
         \x20   <maxretries>2</maxretries>\n\
         \x20   <autoeat>False</autoeat>\n\
         \x20   <env/>\n\
         \x20   <layers>\n\
         {map_layer}{reduce_layer}\
         \x20   </layers>\n\
         \x20 </job>\n\
         \x20 <depends>\n\
         \x20   <depend type=\"LAYER_ON_LAYER\" anyframe=\"False\">\n\
         \x20     <depjob>{job}</depjob>\n\
         \x20     <deplayer>reduce</deplayer>\n\
         \x20     <onjob>{job}</onjob>\n\
         \x20     <onlayer>map</onlayer>\n\
         \x20   </depend>\n\
         \x20 </depends>\n\
         </spec>\n",
        show = escape(&spec.show),
        shot = escape(&spec.shot),
        user = escape(&spec.user),
        map_layer = layer("map", "Render", &sh_join(&map), &spec.frame_range(), spec.chunk),
        reduce_layer = layer("reduce", "Util", &sh_join(&reduce), "1", 1),
    );
    vec![JobFile {
        name: SPEC,
        text,
        executable: false,
    }]
}

/// Job names are XML NMTOKENs in the DTD: letters, digits, `.-_:` only.
fn xml_name(name: &str) -> String {
    name.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || ".-_:".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}
