using System;
using System.Collections.Generic;
using System.IO;
using System.Text.RegularExpressions;
using UnityEngine;

namespace Meshgaze.Recorder
{
    /// <summary>
    /// Records a meshgaze session in Unity: every gaze sample with the head pose at its time, the
    /// stimulus shown and the model's turntable yaw, into <c>recording.csv</c> (canonical CSV,
    /// head-pose form, Unity's frame), and at the start of each trial the scene file
    /// <c>scenes/&lt;stimulus&gt;.toml</c> that places the mesh where the trial showed it.
    /// Trials: <see cref="BeginTrial(string, Transform, MeshgazeTurntable)"/>,
    /// <see cref="EndTrial"/>. See the package README.
    /// </summary>
    [DisallowMultipleComponent]
    [AddComponentMenu("Meshgaze/Meshgaze Recorder")]
    [DefaultExecutionOrder(10000)] // after tracking and turntables have posed this frame
    public sealed class MeshgazeRecorder : MonoBehaviour
    {
        /// <summary>Where the gaze comes from.</summary>
        public enum ProviderKind { XRInput, TobiiXR, SRanipal, Varjo, Custom }

        /// <summary>How the mesh file given to meshgaze relates to the Unity mesh's local axes.</summary>
        public enum MeshAxes
        {
            /// <summary>The file holds Unity's local vertices with z mirrored, as
            /// <see cref="MeshExport"/> writes them (and the recorder exports them).</summary>
            RecorderExport,
            /// <summary>The file is the one Unity imported (OBJ, FBX), whose importer negates x:
            /// the scene gets an extra half turn about the mesh's up axis.</summary>
            ImportedRightHanded,
        }

        static readonly Regex SafeName = new Regex("^[A-Za-z0-9_.-]+$");

        [Tooltip("The head: the XR camera, whose world pose is the head pose.")]
        public Transform head;
        [Tooltip("Participant ID: the subject column.")]
        public string subjectId = "P01";
        [Tooltip("Session folder for recording.csv and scenes/; empty: persistentDataPath/meshgaze/<subject>_<UTC time>.")]
        public string outputDirectory = "";
        public ProviderKind provider = ProviderKind.XRInput;
        [Tooltip("Seconds of head poses kept for samples stamped between frames.")]
        public float headHistorySeconds = 1f;
        [Tooltip("A sample this much later than the newest frame (s) has no head pose and is written invalid.")]
        public float maxHoldSeconds = 0.05f;
        [Tooltip("Write scenes/<stimulus>.obj from the stimulus' MeshFilter (axes as meshgaze expects).")]
        public bool exportMeshes = true;
        [Tooltip("How the mesh file you give meshgaze relates to the Unity mesh (default for BeginTrial).")]
        public MeshAxes meshAxes = MeshAxes.RecorderExport;
        [Tooltip("Start the session in Start() (otherwise call StartSession()).")]
        public bool startOnStart = true;

        /// <summary>The provider in use; set it before <see cref="StartSession"/> for
        /// <see cref="ProviderKind.Custom"/> (or to override <see cref="provider"/>).</summary>
        public IGazeProvider GazeProvider { get; set; }

        /// <summary>The session folder, once started.</summary>
        public string SessionDirectory { get; private set; }
        public bool Recording { get { return csv != null; } }
        public bool InTrial { get { return trialName != null; } }
        /// <summary>Rows written this session.</summary>
        public long RowsWritten { get; private set; }
        /// <summary>Rows written invalid because no head pose was known at their time.</summary>
        public long RowsWithoutHeadPose { get; private set; }

        readonly List<GazeSample> buffer = new List<GazeSample>();
        readonly Dictionary<string, SceneDescription> scenes = new Dictionary<string, SceneDescription>();
        HeadPoseHistory history;
        CanonicalCsvWriter csv;
        string trialName;
        double trialStart;
        MeshgazeTurntable trialTurntable;
        bool reportedNoHead, reportedNoProvider;

        void Start()
        {
            if (startOnStart && !Recording) StartSession();
        }

        /// <summary>Opens the session folder and the recording; creates the provider.</summary>
        public void StartSession()
        {
            if (Recording) throw new InvalidOperationException("the session is already recording");
            if (subjectId == null || !SafeName.IsMatch(subjectId))
                throw new ArgumentException("subjectId must be letters, digits, '_', '-' or '.', got '" + subjectId + "'");
            string dir = outputDirectory;
            if (string.IsNullOrEmpty(dir))
                dir = Path.Combine(Path.Combine(Application.persistentDataPath, "meshgaze"),
                                   subjectId + "_" + DateTime.UtcNow.ToString("yyyyMMdd'T'HHmmss'Z'"));
            if (GazeProvider == null) GazeProvider = CreateProvider(provider);
            Directory.CreateDirectory(Path.Combine(dir, "scenes"));
            csv = new CanonicalCsvWriter(Path.Combine(dir, "recording.csv"));
            SessionDirectory = dir;
            history = new HeadPoseHistory(headHistorySeconds);
            scenes.Clear();
            RowsWritten = 0;
            RowsWithoutHeadPose = 0;
            Debug.Log("meshgaze: recording to " + csv.PartialPath);
        }

        /// <summary>Ends a running trial, closes the recording and renames it to recording.csv.</summary>
        public void EndSession()
        {
            if (!Recording) return;
            if (InTrial) EndTrial();
            csv.Close();
            Debug.Log("meshgaze: " + RowsWritten + " rows in " + csv.FinalPath);
            csv = null;
            var d = GazeProvider as IDisposable;
            if (d != null) d.Dispose();
        }

        /// <summary>Starts a trial with the recorder's <see cref="meshAxes"/>.</summary>
        public void BeginTrial(string stimulusName, Transform stimulus, MeshgazeTurntable turntable)
        {
            BeginTrial(stimulusName, stimulus, turntable, meshAxes);
        }

        /// <summary>
        /// Starts a trial now: restarts the turntable (if any), writes
        /// <c>scenes/&lt;stimulusName&gt;.toml</c> (and the mesh, see <see cref="exportMeshes"/>),
        /// and from now on writes every sample with this stimulus, <c>t</c> in seconds from now.
        /// The stimulus must have a uniform scale; the same name must keep the same pose.
        /// </summary>
        public void BeginTrial(string stimulusName, Transform stimulus, MeshgazeTurntable turntable, MeshAxes axes)
        {
            if (!Recording) StartSession();
            if (InTrial) throw new InvalidOperationException("trial '" + trialName + "' is still running: call EndTrial() first");
            if (stimulusName == null || !SafeName.IsMatch(stimulusName) || stimulusName.Trim('.').Length == 0)
                throw new ArgumentException("the stimulus name must be letters, digits, '_', '-' or '.' (it names a file and a CSV field), got '" + stimulusName + "'");
            if (stimulus == null) throw new ArgumentNullException("stimulus");
            double now = Time.unscaledTimeAsDouble;
            if (turntable != null) turntable.Restart(now);
            var scene = Describe(stimulusName, stimulus, turntable, axes);
            SceneDescription earlier;
            if (scenes.TryGetValue(stimulusName, out earlier) && !earlier.SamePose(scene))
                throw new InvalidOperationException("stimulus '" + stimulusName + "' was shown at another pose earlier in this session; " +
                                                    "give the trials different stimulus names");
            scenes[stimulusName] = scene;
            scene.Write(Path.Combine(Path.Combine(SessionDirectory, "scenes"), stimulusName + ".toml"));
            if (exportMeshes && axes == MeshAxes.RecorderExport)
            {
                var mf = stimulus.GetComponent<MeshFilter>();
                if (mf != null && mf.sharedMesh != null)
                    MeshExport.WriteObj(mf.sharedMesh, stimulusName,
                                        Path.Combine(Path.Combine(SessionDirectory, "scenes"), stimulusName + ".obj"));
            }
            trialName = stimulusName;
            trialStart = now;
            trialTurntable = turntable;
        }

        /// <summary>Writes the samples up to now and ends the trial (the turntable stops).</summary>
        public void EndTrial()
        {
            if (!InTrial) return;
            double now = Time.unscaledTimeAsDouble;
            Tick(now);
            if (trialTurntable != null) trialTurntable.Stop(now);
            trialName = null;
            trialTurntable = null;
        }

        /// <summary>The scene of a stimulus as the trial shows it: pose at zero yaw, checked.</summary>
        static SceneDescription Describe(string name, Transform stimulus, MeshgazeTurntable turntable, MeshAxes axes)
        {
            Vector3 s = stimulus.lossyScale;
            float scale = s.x;
            float tol = 1e-4f * Mathf.Max(Mathf.Abs(s.x), Mathf.Max(Mathf.Abs(s.y), Mathf.Abs(s.z)));
            if (!(scale > 0f) || Mathf.Abs(s.y - scale) > tol || Mathf.Abs(s.z - scale) > tol)
                throw new ArgumentException("stimulus '" + name + "' has a non-uniform or non-positive scale " + s +
                                            "; meshgaze's scene has one mesh_scale");
            Quaternion rotation = turntable != null ? turntable.BaseRotation : stimulus.rotation;
            if (axes == MeshAxes.ImportedRightHanded)
                rotation = rotation * Quaternion.AngleAxis(180f, Vector3.up);
            var d = new SceneDescription
            {
                stimulus = name,
                position = stimulus.position,
                rotation = Quaternion.Normalize(rotation),
                scale = scale,
                turntableSpeedDegPerSecond = turntable != null ? turntable.speedDegPerSecond : 0f,
                turntableStartYawDeg = turntable != null ? turntable.startYawDeg : 0f,
            };
            Vector3 p = d.position;
            Quaternion q = d.rotation;
            if (!Finite(p.x, p.y, p.z, q.x, q.y, q.z, q.w, d.turntableSpeedDegPerSecond, d.turntableStartYawDeg))
                throw new ArgumentException("stimulus '" + name + "' has a non-finite pose or turntable");
            return d;
        }

        static bool Finite(params float[] values)
        {
            foreach (float v in values)
                if (float.IsNaN(v) || float.IsInfinity(v)) return false;
            return true;
        }

        void LateUpdate()
        {
            if (Recording) Tick(Time.unscaledTimeAsDouble);
        }

        void OnApplicationQuit()
        {
            EndSession();
        }

        void OnDestroy()
        {
            EndSession();
        }

        /// <summary>One frame: the head pose now, then the provider's new samples, written and
        /// flushed while a trial runs (dropped between trials).</summary>
        void Tick(double now)
        {
            if (head == null)
            {
                if (!reportedNoHead) Debug.LogError("meshgaze: the recorder has no head transform; nothing is recorded");
                reportedNoHead = true;
                return;
            }
            history.Add(now, head.position, head.rotation);
            buffer.Clear();
            if (GazeProvider == null)
            {
                if (!reportedNoProvider) Debug.LogError("meshgaze: the recorder has no gaze provider; nothing is recorded");
                reportedNoProvider = true;
                return;
            }
            GazeProvider.Poll(now, buffer);
            if (!InTrial) return;
            var nan = new Vector3(float.NaN, float.NaN, float.NaN);
            foreach (var s in buffer)
            {
                if (s.time < trialStart) continue;
                Vector3 p;
                Quaternion q;
                bool posed = history.TryGet(s.time, maxHoldSeconds, out p, out q);
                if (!posed)
                {
                    p = nan;
                    q = new Quaternion(float.NaN, float.NaN, float.NaN, float.NaN);
                    RowsWithoutHeadPose++;
                }
                double yaw = trialTurntable != null ? trialTurntable.YawAt(s.time) : 0.0;
                csv.WriteRow(subjectId, s.time - trialStart, p, q, s.eyeOrigin, s.direction,
                             s.valid && posed, yaw, trialName);
                RowsWritten++;
            }
            csv.Flush();
        }

        static IGazeProvider CreateProvider(ProviderKind kind)
        {
            switch (kind)
            {
                case ProviderKind.XRInput:
                    return new XRInputGazeProvider();
#if MESHGAZE_TOBII
                case ProviderKind.TobiiXR:
                    return new TobiiXRGazeProvider();
#endif
#if MESHGAZE_SRANIPAL
                case ProviderKind.SRanipal:
                    return new SRanipalGazeProvider();
#endif
#if MESHGAZE_VARJO
                case ProviderKind.Varjo:
                    return new VarjoGazeProvider();
#endif
                case ProviderKind.Custom:
                    throw new InvalidOperationException("provider Custom: set GazeProvider before StartSession()");
                default:
                    string define = kind == ProviderKind.TobiiXR ? "MESHGAZE_TOBII"
                                  : kind == ProviderKind.SRanipal ? "MESHGAZE_SRANIPAL" : "MESHGAZE_VARJO";
                    throw new NotSupportedException("provider " + kind + " needs its SDK and the scripting define " +
                                                    define + " (see the package README)");
            }
        }
    }
}
